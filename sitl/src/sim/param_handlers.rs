//! PARAM_REQUEST_LIST / PARAM_REQUEST_READ / PARAM_SET on the vehicle, and the values the
//! flight code reads from the parameter table (see [`crate::params`]).
use mavlink::dialects::ardupilotmega::{
    MavMessage, MavSeverity, PARAM_REQUEST_READ_DATA, PARAM_SET_DATA,
};

use super::Sim;
use crate::personality::Personality;

impl Sim {
    pub(super) fn on_param_request_list(&mut self) -> Vec<MavMessage> {
        self.params.on_request_list()
    }

    pub(super) fn on_param_request_read(&mut self, d: &PARAM_REQUEST_READ_DATA) -> Vec<MavMessage> {
        match self.params.on_request_read(&d.param_id, d.param_index) {
            Ok(m) => vec![m],
            Err(text) => {
                if self.cfg.personality == Personality::Px4 {
                    self.statustext(MavSeverity::MAV_SEVERITY_ERROR, &text);
                }
                vec![]
            }
        }
    }

    pub(super) fn on_param_set(&mut self, d: &PARAM_SET_DATA) -> Vec<MavMessage> {
        match self.params.on_set(d) {
            Ok((i, old, new)) => {
                let name = self.params.defs()[i].name;
                self.event("param", format!("{name} {old} -> {new}"));
                self.param_changed(name, new);
                vec![self.params.value_msg(i)]
            }
            Err((reply, e)) => {
                self.event("param", format!("refused: {e}"));
                let silent = self.cfg.personality == Personality::ArduPilot
                    && matches!(
                        e,
                        crate::params::ParamSetError::Unknown(_)
                            | crate::params::ParamSetError::NotFinite(_)
                    );
                if !silent {
                    self.statustext(MavSeverity::MAV_SEVERITY_WARNING, &e.to_string());
                }
                reply
                    .map(|i| self.params.value_msg(i))
                    .into_iter()
                    .collect()
            }
        }
    }

    /// Immediate effects of a changed parameter (the rest is read where it is used).
    fn param_changed(&mut self, name: &str, value: f64) {
        match name {
            "MPC_XY_CRUISE" => self.cruise_speed_m_s = value,
            "WPNAV_SPEED" => self.cruise_speed_m_s = value / 100.0,
            _ => {}
        }
    }

    /// Default waypoint acceptance radius, m (PX4 NAV_ACC_RAD, ArduPilot WPNAV_RADIUS cm).
    pub(super) fn accept_radius_m(&self) -> f64 {
        match self.cfg.personality {
            Personality::Px4 => self.params.get_or("NAV_ACC_RAD", 2.0),
            Personality::ArduPilot => self.params.get_or("WPNAV_RADIUS", 200.0) / 100.0,
        }
    }

    /// Take-off altitude above home when a command does not say, m (PX4 MIS_TAKEOFF_ALT).
    pub(super) fn default_takeoff_alt_m(&self) -> f64 {
        self.params.get_or("MIS_TAKEOFF_ALT", 2.5)
    }

    /// PX4: offboard stream loss before falling back to hold (COM_OF_LOSS_T); ArduPilot:
    /// GUIDED velocity command timeout (GUID_TIMEOUT), s.
    pub(super) fn external_timeout_s(&self) -> f64 {
        match self.cfg.personality {
            Personality::Px4 => self.params.get_or("COM_OF_LOSS_T", 1.0),
            Personality::ArduPilot => self.params.get_or("GUID_TIMEOUT", 3.0),
        }
    }

    /// RTL return altitude above home, m (PX4 RTL_RETURN_ALT, ArduPilot RTL_ALT cm).
    pub(super) fn rtl_alt_m(&self) -> f64 {
        match self.cfg.personality {
            Personality::Px4 => self.params.get_or("RTL_RETURN_ALT", self.cfg.rtl_alt_m),
            Personality::ArduPilot => self
                .params
                .get("RTL_ALT")
                .map_or(self.cfg.rtl_alt_m, |cm| cm / 100.0),
        }
    }

    /// Climb speed limit in AUTO, m/s (PX4 MPC_Z_V_AUTO_UP, ArduPilot WPNAV_SPEED_UP cm/s).
    pub(super) fn auto_climb_m_s(&self) -> f64 {
        match self.cfg.personality {
            Personality::Px4 => self.params.get_or("MPC_Z_V_AUTO_UP", 3.0),
            Personality::ArduPilot => self.params.get_or("WPNAV_SPEED_UP", 250.0) / 100.0,
        }
    }

    /// Descent speed limit in AUTO, m/s (PX4 MPC_Z_V_AUTO_DN, ArduPilot WPNAV_SPEED_DN cm/s).
    pub(super) fn auto_descent_m_s(&self) -> f64 {
        match self.cfg.personality {
            Personality::Px4 => self.params.get_or("MPC_Z_V_AUTO_DN", 1.5),
            Personality::ArduPilot => self.params.get_or("WPNAV_SPEED_DN", 150.0) / 100.0,
        }
    }

    /// Whether a camera is configured (PX4 TRIG_MODE > 0, ArduPilot CAM1_TYPE != 0).
    pub(super) fn camera_enabled(&self) -> bool {
        match self.cfg.personality {
            Personality::Px4 => self.params.get_or("TRIG_MODE", 4.0) > 0.0,
            Personality::ArduPilot => self.params.get_or("CAM1_TYPE", 1.0) != 0.0,
        }
    }

    /// Whether a gimbal is configured (PX4 MNT_MODE_IN >= 0, ArduPilot MNT1_TYPE != 0).
    pub(super) fn gimbal_enabled(&self) -> bool {
        match self.cfg.personality {
            Personality::Px4 => self.params.get_or("MNT_MODE_IN", 4.0) >= 0.0,
            Personality::ArduPilot => self.params.get_or("MNT1_TYPE", 1.0) != 0.0,
        }
    }
}
