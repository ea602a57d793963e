//! Telemetry: message builders and the stream scheduler (link-time intervals, changed by
//! MAV_CMD_SET_MESSAGE_INTERVAL, one-shot by MAV_CMD_REQUEST_MESSAGE).
use mavlink::dialects::ardupilotmega::*;
use rand::Rng;

use super::{Capture, Sim};
use crate::personality::{FlightMode, Personality};

/// A vector's x, y, z as MAVLink's `f32` fields.
fn f32s(v: &nalgebra::Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

/// MAVLink message id of a streamed or requestable message.
pub type StreamId = u32;

/// One telemetry stream.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Stream {
    pub id: StreamId,
    /// Interval, s (link time); `None` = disabled.
    pub interval_s: Option<f64>,
    pub default_s: Option<f64>,
    pub next_s: f64,
}

/// Message ids this vehicle can build (for REQUEST_MESSAGE and SET_MESSAGE_INTERVAL).
pub const BUILDABLE: [StreamId; 15] = [
    0, 1, 24, 30, 31, 32, 33, 42, 74, 85, 147, 148, 242, 245, 253,
];

/// Default streams: (message id, interval s).
pub fn default_streams() -> Vec<(StreamId, f64)> {
    vec![
        (0, 1.0),   // HEARTBEAT
        (1, 1.0),   // SYS_STATUS
        (24, 0.2),  // GPS_RAW_INT
        (30, 0.05), // ATTITUDE
        (32, 0.1),  // LOCAL_POSITION_NED
        (33, 0.1),  // GLOBAL_POSITION_INT
        (42, 1.0),  // MISSION_CURRENT
        (74, 0.25), // VFR_HUD
        (147, 1.0), // BATTERY_STATUS
        (242, 2.0), // HOME_POSITION
        (245, 1.0), // EXTENDED_SYS_STATE
    ]
}

pub(super) fn streams_from_defaults() -> Vec<Stream> {
    let mut v: Vec<Stream> = BUILDABLE
        .iter()
        .map(|&id| Stream {
            id,
            interval_s: None,
            default_s: None,
            next_s: 0.0,
        })
        .collect();
    for (id, dt) in default_streams() {
        if let Some(s) = v.iter_mut().find(|s| s.id == id) {
            s.interval_s = Some(dt);
            s.default_s = Some(dt);
        }
    }
    v
}

impl Sim {
    pub(super) fn run_streams(&mut self) {
        let now = self.link_s;
        for i in 0..self.streams.len() {
            let (id, interval, next) = {
                let s = &self.streams[i];
                (s.id, s.interval_s, s.next_s)
            };
            let Some(dt) = interval else { continue };
            if now + 1e-9 < next {
                continue;
            }
            let next = if now - next > dt { now + dt } else { next + dt };
            self.streams[i].next_s = next;
            if id == 242 && !self.home_set {
                continue;
            }
            if let Some(m) = self.build_message(id) {
                self.outbox.push(m);
            }
        }
    }

    /// MAV_CMD_SET_MESSAGE_INTERVAL: `interval_us` −1 disables, 0 restores the default.
    pub(super) fn set_interval(&mut self, id: StreamId, interval_us: f32) -> bool {
        let now = self.link_s;
        let Some(s) = self.streams.iter_mut().find(|s| s.id == id) else {
            return false;
        };
        s.interval_s = if interval_us < 0.0 {
            None
        } else if interval_us == 0.0 {
            s.default_s
        } else {
            Some((f64::from(interval_us) * 1e-6).max(0.001))
        };
        s.next_s = now;
        true
    }

    fn boot_ms(&self) -> u32 {
        (self.time_s * 1000.0) as u32
    }

    /// Builds message `id` from the current state, if this vehicle knows it.
    pub fn build_message(&mut self, id: StreamId) -> Option<MavMessage> {
        Some(match id {
            0 => self.heartbeat_msg(),
            1 => self.sys_status_msg(),
            24 => self.gps_raw_msg(),
            30 => self.attitude_msg(),
            31 => self.attitude_quaternion_msg(),
            32 => self.local_position_msg(),
            33 => self.global_position_msg(),
            42 => self.mission_current_msg(),
            74 => self.vfr_hud_msg(),
            85 => self.position_target_msg(),
            147 => self.battery_msg(),
            148 => self.autopilot_version_msg(),
            242 => self.home_position_msg(),
            245 => self.extended_sys_state_msg(),
            285 => self.gimbal_status_msg(),
            253 => MavMessage::STATUSTEXT(STATUSTEXT_DATA {
                severity: MavSeverity::MAV_SEVERITY_INFO,
                text: "scanplan-sitl ready".into(),
                id: 0,
                chunk_seq: 0,
            }),
            _ => return None,
        })
    }

    /// HEARTBEAT as the personality sends it.
    pub fn heartbeat_msg(&self) -> MavMessage {
        let mut base = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
        if self.armed {
            base |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
        }
        base |= match self.mode {
            FlightMode::Manual | FlightMode::AltHold => {
                MavModeFlag::MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
                    | MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED
            }
            FlightMode::PosHold => {
                MavModeFlag::MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
                    | MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED
                    | MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED
            }
            _ => {
                MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED
                    | MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED
                    | MavModeFlag::MAV_MODE_FLAG_AUTO_ENABLED
            }
        };
        let status = if !self.home_set && self.time_s < 1.0 {
            MavState::MAV_STATE_BOOT
        } else if self.armed {
            MavState::MAV_STATE_ACTIVE
        } else {
            MavState::MAV_STATE_STANDBY
        };
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: self.cfg.personality.encode_mode(self.mode),
            mavtype: MavType::MAV_TYPE_QUADROTOR,
            autopilot: self.cfg.personality.autopilot(),
            base_mode: base,
            system_status: status,
            mavlink_version: 3,
        })
    }

    /// AUTOPILOT_VERSION with the capability bits clients check before uploading.
    pub fn autopilot_version_msg(&self) -> MavMessage {
        let caps = MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_INT
            | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
            | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_COMMAND_INT
            | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MAVLINK2
            | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
            | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
            | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
            | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
            | match self.cfg.personality {
                // How integer parameters travel in PARAM_VALUE's float (see crate::params).
                Personality::Px4 => {
                    MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
                }
                Personality::ArduPilot => {
                    MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                        | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
                }
            };
        // Version words: major<<24 | minor<<16 | patch<<8 | type (255 = official release).
        let (sw, vendor) = match self.cfg.personality {
            Personality::Px4 => ((1 << 24) | (15 << 16) | 0xff, 0x26ac),
            Personality::ArduPilot => ((4 << 24) | (5 << 16) | (7 << 8) | 0xff, 0x1209),
        };
        MavMessage::AUTOPILOT_VERSION(AUTOPILOT_VERSION_DATA {
            capabilities: caps,
            uid: 0x5343_414e_0000_0000 | self.cfg.seed & 0xffff_ffff,
            flight_sw_version: sw,
            middleware_sw_version: sw,
            os_sw_version: 0,
            board_version: 0,
            vendor_id: vendor,
            product_id: 0x0011,
            flight_custom_version: *b"sitl\0\0\0\0",
            middleware_custom_version: [0; 8],
            os_custom_version: [0; 8],
            uid2: [0; 18],
        })
    }

    fn sensors() -> MavSysStatusSensor {
        MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_GYRO
            | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_ACCEL
            | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_MAG
            | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
            | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_GPS
            | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
            | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
            | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
            | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
            | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
            | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_BATTERY
            | MavSysStatusSensor::MAV_SYS_STATUS_PREARM_CHECK
    }

    fn battery(&self) -> (f64, f64, i8) {
        let capacity_mah = 5000.0;
        let frac = (1.0 - self.consumed_mah / capacity_mah).clamp(0.0, 1.0);
        let volts = 4.0 * (3.5 + 0.7 * frac);
        // ≈ 0.9 A per newton of thrust (≈ 13 A at hover) plus 0.5 A for the avionics.
        let amps = if self.armed {
            self.quad.thrust_n * 0.9 + 0.5
        } else {
            0.5
        };
        (volts, amps, (frac * 100.0).round() as i8)
    }

    fn sys_status_msg(&self) -> MavMessage {
        let all = Self::sensors();
        let mut health = all;
        if !self.home_set {
            health.remove(MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_GPS);
            health.remove(MavSysStatusSensor::MAV_SYS_STATUS_PREARM_CHECK);
        }
        // Geofence: present once a fence list is stored (ArduPilot also with FENCE_ENABLE),
        // enabled when enforced (PX4: always; ArduPilot: FENCE_ENABLE = 1), healthy unless
        // breached.
        let fence = MavSysStatusSensor::MAV_SYS_STATUS_GEOFENCE;
        let uploaded = !self.fence_zones.is_empty();
        let enforced = match self.cfg.personality {
            Personality::Px4 => uploaded,
            Personality::ArduPilot => self.params.get_or("FENCE_ENABLE", 0.0) >= 1.0,
        };
        let mut present = all;
        let mut enabled = all;
        if uploaded || enforced {
            present |= fence;
        }
        if enforced {
            enabled |= fence;
            if self.fence_breached.is_none() {
                health |= fence;
            }
        }
        let (v, a, pct) = self.battery();
        MavMessage::SYS_STATUS(SYS_STATUS_DATA {
            onboard_control_sensors_present: present,
            onboard_control_sensors_enabled: enabled,
            onboard_control_sensors_health: health,
            load: 250,
            voltage_battery: (v * 1000.0) as u16,
            current_battery: (a * 100.0) as i16,
            battery_remaining: pct,
            ..SYS_STATUS_DATA::DEFAULT
        })
    }

    fn gps_raw_msg(&mut self) -> MavMessage {
        let settle = self.cfg.prearm_settle_s;
        let (fix, sats, eph) = if self.home_set {
            (GpsFixType::GPS_FIX_TYPE_3D_FIX, 14, 70)
        } else if self.time_s > 0.5 * settle {
            (GpsFixType::GPS_FIX_TYPE_2D_FIX, 6, 250)
        } else {
            (GpsFixType::GPS_FIX_TYPE_NO_FIX, 2, 9999)
        };
        let s = &self.quad.state;
        // Seeded receiver noise (≈ 0.3 m, 0.5 m vertical).
        let n: f64 = self.rng.random_range(-0.3..0.3);
        let e: f64 = self.rng.random_range(-0.3..0.3);
        let d: f64 = self.rng.random_range(-0.5..0.5);
        let p = self.pos() + nalgebra::Vector3::new(n, e, d);
        let g = self.origin.to_geo(&p);
        let vel = s.vel_ned_m_s.xy().norm();
        let cog = s
            .vel_ned_m_s
            .y
            .atan2(s.vel_ned_m_s.x)
            .to_degrees()
            .rem_euclid(360.0);
        MavMessage::GPS_RAW_INT(GPS_RAW_INT_DATA {
            time_usec: (self.time_s * 1e6) as u64,
            lat: g.lat_deg_e7(),
            lon: g.lon_deg_e7(),
            alt: (g.alt_m * 1000.0) as i32,
            eph,
            epv: eph + 30,
            vel: (vel * 100.0) as u16,
            cog: (cog * 100.0) as u16,
            fix_type: fix,
            satellites_visible: sats,
            alt_ellipsoid: (g.alt_m * 1000.0) as i32,
            h_acc: u32::from(eph) * 10,
            v_acc: u32::from(eph) * 15,
            vel_acc: 200,
            hdg_acc: 0,
            yaw: 0,
        })
    }

    fn attitude_msg(&self) -> MavMessage {
        let s = &self.quad.state;
        let (r, p, y) = s.euler_rad();
        let [rollspeed, pitchspeed, yawspeed] = f32s(&s.rate_frd_rad_s);
        MavMessage::ATTITUDE(ATTITUDE_DATA {
            time_boot_ms: self.boot_ms(),
            roll: r as f32,
            pitch: p as f32,
            yaw: y as f32,
            rollspeed,
            pitchspeed,
            yawspeed,
        })
    }

    fn attitude_quaternion_msg(&self) -> MavMessage {
        let s = &self.quad.state;
        let q = s.att.quaternion();
        let [rollspeed, pitchspeed, yawspeed] = f32s(&s.rate_frd_rad_s);
        MavMessage::ATTITUDE_QUATERNION(ATTITUDE_QUATERNION_DATA {
            time_boot_ms: self.boot_ms(),
            q1: q.w as f32,
            q2: q.i as f32,
            q3: q.j as f32,
            q4: q.k as f32,
            rollspeed,
            pitchspeed,
            yawspeed,
            repr_offset_q: [0.0; 4],
        })
    }

    fn local_position_msg(&self) -> MavMessage {
        let [x, y, z] = f32s(&self.pos());
        let [vx, vy, vz] = f32s(&self.quad.state.vel_ned_m_s);
        MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
            time_boot_ms: self.boot_ms(),
            x,
            y,
            z,
            vx,
            vy,
            vz,
        })
    }

    fn global_position_msg(&self) -> MavMessage {
        let s = &self.quad.state;
        let est = self.pos();
        let g = self.origin.to_geo(&est);
        let hdg = s.yaw_rad().to_degrees().rem_euclid(360.0);
        MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
            time_boot_ms: self.boot_ms(),
            lat: g.lat_deg_e7(),
            lon: g.lon_deg_e7(),
            alt: (g.alt_m * 1000.0).round() as i32,
            relative_alt: (-est.z * 1000.0).round() as i32,
            vx: (s.vel_ned_m_s.x * 100.0).round() as i16,
            vy: (s.vel_ned_m_s.y * 100.0).round() as i16,
            vz: (s.vel_ned_m_s.z * 100.0).round() as i16,
            hdg: ((hdg * 100.0).round() as u16) % 36000,
        })
    }

    /// MISSION_CURRENT with the mission-state extension fields.
    pub fn mission_current_msg(&self) -> MavMessage {
        let n = self.missions.mission().len() as u16;
        MavMessage::MISSION_CURRENT(MISSION_CURRENT_DATA {
            seq: self.mission_seq,
            total: if n == 0 {
                u16::MAX
            } else {
                self.missions
                    .count(MavMissionType::MAV_MISSION_TYPE_MISSION)
            },
            mission_state: self.mission_state,
            mission_mode: u8::from(self.mode == FlightMode::Mission),
            mission_id: self
                .missions
                .store(MavMissionType::MAV_MISSION_TYPE_MISSION)
                .opaque_id,
            fence_id: self
                .missions
                .store(MavMissionType::MAV_MISSION_TYPE_FENCE)
                .opaque_id,
            rally_points_id: self
                .missions
                .store(MavMissionType::MAV_MISSION_TYPE_RALLY)
                .opaque_id,
        })
    }

    fn vfr_hud_msg(&self) -> MavMessage {
        let s = &self.quad.state;
        let g = self.origin.to_geo(&s.pos_ned_m);
        let hover = self.quad.params.max_thrust_n.max(1e-6);
        MavMessage::VFR_HUD(VFR_HUD_DATA {
            airspeed: s.vel_ned_m_s.norm() as f32,
            groundspeed: s.vel_ned_m_s.xy().norm() as f32,
            alt: g.alt_m as f32,
            climb: (-s.vel_ned_m_s.z) as f32,
            heading: s.yaw_rad().to_degrees().rem_euclid(360.0) as i16,
            throttle: (self.quad.thrust_n / hover * 100.0) as u16,
        })
    }

    fn position_target_msg(&self) -> MavMessage {
        let (t, yaw) = match self.mode {
            FlightMode::Mission => (self.auto.target, self.auto.yaw),
            _ => (self.hold_pos, self.hold_yaw),
        };
        MavMessage::POSITION_TARGET_LOCAL_NED(POSITION_TARGET_LOCAL_NED_DATA {
            time_boot_ms: self.boot_ms(),
            x: t.x as f32,
            y: t.y as f32,
            z: t.z as f32,
            yaw: yaw as f32,
            type_mask: PositionTargetTypemask::POSITION_TARGET_TYPEMASK_VX_IGNORE
                | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_VY_IGNORE
                | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_VZ_IGNORE
                | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_AX_IGNORE
                | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_AY_IGNORE
                | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_AZ_IGNORE
                | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE,
            coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
            ..POSITION_TARGET_LOCAL_NED_DATA::DEFAULT
        })
    }

    fn battery_msg(&self) -> MavMessage {
        let (v, a, pct) = self.battery();
        let cell = (v / 4.0 * 1000.0) as u16;
        let mut voltages = [u16::MAX; 10];
        voltages[..4].fill(cell);
        MavMessage::BATTERY_STATUS(BATTERY_STATUS_DATA {
            current_consumed: self.consumed_mah as i32,
            energy_consumed: -1,
            temperature: i16::MAX,
            voltages,
            current_battery: (a * 100.0) as i16,
            id: 0,
            battery_function: MavBatteryFunction::MAV_BATTERY_FUNCTION_ALL,
            mavtype: MavBatteryType::MAV_BATTERY_TYPE_LIPO,
            battery_remaining: pct,
            time_remaining: 0,
            charge_state: MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_OK,
            voltages_ext: [0; 4],
            mode: MavBatteryMode::MAV_BATTERY_MODE_UNKNOWN,
            fault_bitmask: MavBatteryFault::empty(),
        })
    }

    /// HOME_POSITION (home is the NED origin, on the ground).
    pub fn home_position_msg(&self) -> MavMessage {
        let h = self.cfg.home;
        MavMessage::HOME_POSITION(HOME_POSITION_DATA {
            latitude: h.lat_deg_e7(),
            longitude: h.lon_deg_e7(),
            altitude: (h.alt_m * 1000.0).round() as i32,
            x: 0.0,
            y: 0.0,
            z: 0.0,
            q: [1.0, 0.0, 0.0, 0.0],
            approach_x: 0.0,
            approach_y: 0.0,
            approach_z: 0.0,
            time_usec: (self.time_s * 1e6) as u64,
        })
    }

    fn extended_sys_state_msg(&self) -> MavMessage {
        let landed = if !self.airborne {
            if self.armed && !self.quad.on_ground() {
                MavLandedState::MAV_LANDED_STATE_TAKEOFF
            } else {
                MavLandedState::MAV_LANDED_STATE_ON_GROUND
            }
        } else if matches!(self.mode, FlightMode::Land)
            || (self.mode == FlightMode::Mission && self.auto.descending)
        {
            MavLandedState::MAV_LANDED_STATE_LANDING
        } else if self.takeoff_target.is_some() {
            MavLandedState::MAV_LANDED_STATE_TAKEOFF
        } else {
            MavLandedState::MAV_LANDED_STATE_IN_AIR
        };
        MavMessage::EXTENDED_SYS_STATE(EXTENDED_SYS_STATE_DATA {
            vtol_state: MavVtolState::MAV_VTOL_STATE_MC,
            landed_state: landed,
        })
    }

    /// GIMBAL_DEVICE_ATTITUDE_STATUS: the camera attitude relative to the vehicle heading
    /// (roll and pitch stabilised in the earth frame), `delta_yaw` = yaw relative to the vehicle.
    fn gimbal_status_msg(&self) -> MavMessage {
        let vehicle_yaw = self.yaw();
        let (_, cam_yaw) = self.camera_attitude();
        let rel_yaw = crate::vehicle::wrap_pi(cam_yaw - vehicle_yaw);
        let q = nalgebra::UnitQuaternion::from_euler_angles(0.0, self.gimbal.pitch_rad, rel_yaw);
        let q = q.quaternion();
        let mut flags = GimbalDeviceFlags::GIMBAL_DEVICE_FLAGS_ROLL_LOCK
            | GimbalDeviceFlags::GIMBAL_DEVICE_FLAGS_PITCH_LOCK
            | GimbalDeviceFlags::GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME;
        if self.gimbal.yaw_lock {
            flags |= GimbalDeviceFlags::GIMBAL_DEVICE_FLAGS_YAW_LOCK;
        }
        MavMessage::GIMBAL_DEVICE_ATTITUDE_STATUS(GIMBAL_DEVICE_ATTITUDE_STATUS_DATA {
            time_boot_ms: self.boot_ms(),
            q: [q.w as f32, q.i as f32, q.j as f32, q.k as f32],
            angular_velocity_x: f32::NAN,
            angular_velocity_y: f32::NAN,
            angular_velocity_z: f32::NAN,
            failure_flags: GimbalDeviceErrorFlags::empty(),
            flags,
            target_system: 0,
            target_component: 0,
            delta_yaw: rel_yaw as f32,
            delta_yaw_velocity: f32::NAN,
            gimbal_device_id: 1,
        })
    }

    pub(super) fn image_captured_msg(&self, c: &Capture) -> MavMessage {
        let q = c.cam_att.quaternion();
        MavMessage::CAMERA_IMAGE_CAPTURED(CAMERA_IMAGE_CAPTURED_DATA {
            time_utc: 0,
            time_boot_ms: (c.t_s * 1000.0) as u32,
            lat: c.geo.lat_deg_e7(),
            lon: c.geo.lon_deg_e7(),
            alt: (c.geo.alt_m * 1000.0).round() as i32,
            relative_alt: (-c.pos_ned_m.z * 1000.0).round() as i32,
            q: [q.w as f32, q.i as f32, q.j as f32, q.k as f32],
            image_index: c.index,
            camera_id: 0,
            capture_result: MavBool::MAV_BOOL_TRUE,
            file_url: format!("sitl://img{:05}.jpg", c.index).as_str().into(),
        })
    }
}
