//! Onboard parameters and the vehicle side of the MAVLink parameter protocol.
//!
//! Each personality carries a small, realistic parameter set with the firmware's names, types,
//! units and defaults; the vehicle reads them while flying (cruise speed, acceptance radius,
//! take-off altitude, offboard / guided loss timeout, RTL altitude, geofence).
//!
//! Protocol (<https://mavlink.io/en/services/parameter.html>):
//! - PARAM_REQUEST_LIST → one PARAM_VALUE per parameter, `param_index` 0..count in a stable
//!   (sorted by name) order, `param_count` = count.
//! - PARAM_REQUEST_READ by `param_id` (when `param_index` = −1) or by `param_index`.
//! - PARAM_SET → the new value echoed as PARAM_VALUE. A write the vehicle refuses is answered
//!   with PARAM_VALUE carrying the unchanged value (the spec's rule for a failed write) and a
//!   STATUSTEXT saying why.
//!
//! Personality rules:
//! - PX4 encodes INT32 values bytewise in the float field (MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE);
//!   unknown names get `[pm] unknown param: NAME` as STATUSTEXT and no PARAM_VALUE; a PARAM_SET whose
//!   `param_type` differs from the parameter's is refused.
//! - ArduPilot casts integer values to float (MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST), ignores
//!   the `param_type` of a PARAM_SET (it knows its own types), and silently ignores unknown
//!   names and NaN / infinite values, as `GCS_Param.cpp` does. Integer values are rounded.
//! - Both refuse values outside the documented range (the firmwares leave this to the GCS's
//!   metadata; the emulator is stricter so that a plan relying on an out-of-range value is
//!   caught in the dry run).
use mavlink::dialects::ardupilotmega::{MavMessage, MavParamType, PARAM_VALUE_DATA};

use crate::personality::Personality;

/// The wire type of a parameter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParamKind {
    /// MAV_PARAM_TYPE_REAL32.
    Real32,
    /// MAV_PARAM_TYPE_INT32.
    Int32,
    /// MAV_PARAM_TYPE_INT16 (ArduPilot's AP_Int16).
    Int16,
    /// MAV_PARAM_TYPE_INT8 (ArduPilot's AP_Int8 enables and enums).
    Int8,
}

impl ParamKind {
    /// The MAVLink type.
    pub fn mav_type(self) -> MavParamType {
        match self {
            ParamKind::Real32 => MavParamType::MAV_PARAM_TYPE_REAL32,
            ParamKind::Int32 => MavParamType::MAV_PARAM_TYPE_INT32,
            ParamKind::Int16 => MavParamType::MAV_PARAM_TYPE_INT16,
            ParamKind::Int8 => MavParamType::MAV_PARAM_TYPE_INT8,
        }
    }
    fn is_int(self) -> bool {
        !matches!(self, ParamKind::Real32)
    }
}

/// One parameter's definition.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamDef {
    /// Name as the firmware spells it (≤ 16 characters).
    pub name: &'static str,
    /// Wire type.
    pub kind: ParamKind,
    /// Default value (in the parameter's own unit).
    pub default: f64,
    /// Smallest accepted value.
    pub min: f64,
    /// Largest accepted value.
    pub max: f64,
    /// Unit and meaning, for humans.
    pub doc: &'static str,
}

/// Why a PARAM_SET was refused.
#[derive(Debug, Clone, PartialEq)]
pub enum ParamSetError {
    /// No parameter of that name.
    Unknown(String),
    /// NaN or infinite.
    NotFinite(String),
    /// The PARAM_SET's `param_type` is not the parameter's type (PX4).
    TypeMismatch(String),
    /// Outside `[min, max]`.
    OutOfRange {
        /// Parameter name.
        name: String,
        /// The refused value.
        value: f64,
        /// Accepted range.
        min: f64,
        /// Accepted range.
        max: f64,
    },
}

/// The parameter table of one vehicle.
#[derive(Debug, Clone, PartialEq)]
pub struct Params {
    personality: Personality,
    defs: Vec<ParamDef>,
    values: Vec<f64>,
}

/// A parameter's definition in one line (`(min, max)` its accepted range).
const fn def(
    name: &'static str,
    kind: ParamKind,
    default: f64,
    (min, max): (f64, f64),
    doc: &'static str,
) -> ParamDef {
    ParamDef {
        name,
        kind,
        default,
        min,
        max,
        doc,
    }
}

/// PX4's navigation parameters with fixed defaults: take-off altitude,
/// acceptance radius, offboard loss, autonomous climb, descent and
/// acceleration.
const PX4_NAVIGATION: [ParamDef; 6] = [
    def(
        "MIS_TAKEOFF_ALT",
        ParamKind::Real32,
        2.5,
        (0.0, 80.0),
        "m take-off altitude above home",
    ),
    def(
        "COM_OF_LOSS_T",
        ParamKind::Real32,
        1.0,
        (0.0, 60.0),
        "s offboard loss timeout",
    ),
    def(
        "NAV_ACC_RAD",
        ParamKind::Real32,
        2.0,
        (0.05, 200.0),
        "m waypoint acceptance radius (PX4 default 10; emulator 2)",
    ),
    def(
        "MPC_Z_V_AUTO_UP",
        ParamKind::Real32,
        3.0,
        (0.5, 8.0),
        "m/s climb speed in autonomous modes",
    ),
    def(
        "MPC_Z_V_AUTO_DN",
        ParamKind::Real32,
        1.5,
        (0.5, 4.0),
        "m/s descent speed in autonomous modes",
    ),
    def(
        "MPC_ACC_HOR",
        ParamKind::Real32,
        3.0,
        (2.0, 15.0),
        "m/s^2 horizontal acceleration in autonomous modes (reported only)",
    ),
];

/// PX4's geofence parameters.
const PX4_GEOFENCE: [ParamDef; 3] = [
    def(
        "GF_ACTION",
        ParamKind::Int32,
        2.0,
        (0.0, 5.0),
        "geofence action: 0 none 1 warn 2 hold 3 RTL 4 terminate 5 land",
    ),
    def(
        "GF_MAX_HOR_DIST",
        ParamKind::Real32,
        0.0,
        (0.0, 10000.0),
        "m max horizontal distance from home (0 off)",
    ),
    def(
        "GF_MAX_VER_DIST",
        ParamKind::Real32,
        0.0,
        (0.0, 10000.0),
        "m max altitude above home (0 off)",
    ),
];

/// PX4's system, camera and gimbal parameters.
const PX4_SYSTEM_AND_PAYLOAD: [ParamDef; 4] = [
    def(
        "SYS_AUTOSTART",
        ParamKind::Int32,
        4001.0,
        (0.0, 9_999_999.0),
        "airframe (4001 generic quad)",
    ),
    def(
        "MAV_SYS_ID",
        ParamKind::Int32,
        1.0,
        (1.0, 250.0),
        "MAVLink system id (read at boot)",
    ),
    def(
        "TRIG_MODE",
        ParamKind::Int32,
        4.0,
        (0.0, 4.0),
        "camera trigger: 0 disabled (firmware default), 4 distance on command",
    ),
    def(
        "MNT_MODE_IN",
        ParamKind::Int32,
        4.0,
        (-1.0, 4.0),
        "gimbal input: -1 disabled (firmware default), 4 MAVLink gimbal v2",
    ),
];

/// ArduPilot's navigation parameters with fixed defaults: waypoint radius,
/// climb, descent and acceleration, guided timeout.
const ARDUPILOT_NAVIGATION: [ParamDef; 5] = [
    def(
        "WPNAV_RADIUS",
        ParamKind::Real32,
        200.0,
        (5.0, 1000.0),
        "cm waypoint radius",
    ),
    def(
        "WPNAV_SPEED_UP",
        ParamKind::Real32,
        250.0,
        (10.0, 1000.0),
        "cm/s waypoint climb speed",
    ),
    def(
        "WPNAV_SPEED_DN",
        ParamKind::Real32,
        150.0,
        (10.0, 500.0),
        "cm/s waypoint descent speed",
    ),
    def(
        "WPNAV_ACCEL",
        ParamKind::Real32,
        250.0,
        (50.0, 500.0),
        "cm/s^2 waypoint horizontal acceleration (reported only)",
    ),
    def(
        "GUID_TIMEOUT",
        ParamKind::Real32,
        3.0,
        (0.1, 5.0),
        "s guided velocity/acceleration timeout",
    ),
];

/// ArduPilot's fence parameters.
const ARDUPILOT_FENCE: [ParamDef; 6] = [
    def(
        "FENCE_ENABLE",
        ParamKind::Int8,
        0.0,
        (0.0, 1.0),
        "fence enabled",
    ),
    def(
        "FENCE_TYPE",
        ParamKind::Int8,
        7.0,
        (0.0, 15.0),
        "bitmask: 1 max alt 2 circle 4 polygon 8 min alt",
    ),
    def(
        "FENCE_ACTION",
        ParamKind::Int8,
        1.0,
        (0.0, 5.0),
        "0 report 1 RTL or land 2 land 3 SmartRTL/RTL/land 4 brake/land 5 SmartRTL/land",
    ),
    def(
        "FENCE_ALT_MAX",
        ParamKind::Real32,
        100.0,
        (10.0, 1000.0),
        "m max altitude above home",
    ),
    def(
        "FENCE_RADIUS",
        ParamKind::Real32,
        300.0,
        (30.0, 10000.0),
        "m circle radius around home",
    ),
    def(
        "FENCE_MARGIN",
        ParamKind::Real32,
        2.0,
        (1.0, 10.0),
        "m distance kept from the fence",
    ),
];

/// ArduPilot's system, camera and mount parameters.
const ARDUPILOT_SYSTEM_AND_PAYLOAD: [ParamDef; 3] = [
    def(
        "CAM1_TYPE",
        ParamKind::Int8,
        1.0,
        (0.0, 7.0),
        "camera 1 type: 0 none, 1 servo (firmware default 0)",
    ),
    def(
        "MNT1_TYPE",
        ParamKind::Int8,
        1.0,
        (0.0, 10.0),
        "mount 1 type: 0 none, 1 servo (firmware default 0)",
    ),
    def(
        "SYSID_THISMAV",
        ParamKind::Int16,
        1.0,
        (1.0, 255.0),
        "MAVLink system id",
    ),
];

/// The two parameters of `p` whose defaults the caller sets: its cruise
/// speed (`cruise_speed_m_s`) and its RTL altitude (`rtl_alt_m`), each in
/// the firmware's own unit.
fn speed_and_rtl_altitude(p: Personality, cruise_speed_m_s: f64, rtl_alt_m: f64) -> [ParamDef; 2] {
    use ParamKind::*;
    match p {
        Personality::Px4 => [
            def(
                "MPC_XY_CRUISE",
                Real32,
                cruise_speed_m_s,
                (3.0, 20.0),
                "m/s mission cruise speed",
            ),
            def(
                "RTL_RETURN_ALT",
                Real32,
                rtl_alt_m,
                (0.0, 150.0),
                "m RTL return altitude above home",
            ),
        ],
        Personality::ArduPilot => [
            def(
                "WPNAV_SPEED",
                Real32,
                cruise_speed_m_s * 100.0,
                (10.0, 2000.0),
                "cm/s waypoint horizontal speed",
            ),
            def(
                "RTL_ALT",
                Int32,
                (rtl_alt_m * 100.0).round(),
                (30.0, 300_000.0),
                "cm RTL altitude",
            ),
        ],
    }
}

/// The parameter set of `p` (sorted by name). `cruise_speed_m_s` and `rtl_alt_m` set the
/// defaults of the personality's cruise-speed and RTL-altitude parameters.
pub fn definitions(p: Personality, cruise_speed_m_s: f64, rtl_alt_m: f64) -> Vec<ParamDef> {
    let fixed: &[&[ParamDef]] = match p {
        Personality::Px4 => &[&PX4_NAVIGATION, &PX4_GEOFENCE, &PX4_SYSTEM_AND_PAYLOAD],
        Personality::ArduPilot => &[
            &ARDUPILOT_NAVIGATION,
            &ARDUPILOT_FENCE,
            &ARDUPILOT_SYSTEM_AND_PAYLOAD,
        ],
    };
    let mut v: Vec<ParamDef> = speed_and_rtl_altitude(p, cruise_speed_m_s, rtl_alt_m)
        .into_iter()
        .chain(fixed.iter().flat_map(|group| group.iter().cloned()))
        .collect();
    v.sort_by(|a, b| a.name.cmp(b.name));
    v
}

fn name_of(id: &mavlink::types::CharArray<16>) -> String {
    let raw: [u8; 16] = (*id).into();
    let end = raw.iter().position(|&b| b == 0).unwrap_or(16);
    String::from_utf8_lossy(&raw[..end]).into_owned()
}

impl Params {
    /// Defaults of personality `p` (see [`definitions`]).
    pub fn new(p: Personality, cruise_speed_m_s: f64, rtl_alt_m: f64) -> Self {
        let defs = definitions(p, cruise_speed_m_s, rtl_alt_m);
        let values = defs.iter().map(|d| d.default).collect();
        Self {
            personality: p,
            defs,
            values,
        }
    }

    /// Number of parameters.
    pub fn len(&self) -> usize {
        self.defs.len()
    }

    /// Whether the table is empty (never, for a personality's table).
    pub fn is_empty(&self) -> bool {
        self.defs.is_empty()
    }

    /// The definitions, in index order.
    pub fn defs(&self) -> &[ParamDef] {
        &self.defs
    }

    fn index_of(&self, name: &str) -> Option<usize> {
        self.defs.iter().position(|d| d.name == name)
    }

    /// Current value of `name`, if it exists.
    pub fn get(&self, name: &str) -> Option<f64> {
        self.index_of(name).map(|i| self.values[i])
    }

    /// Current value of `name`, or `fallback` when this personality has no such parameter.
    pub fn get_or(&self, name: &str, fallback: f64) -> f64 {
        self.get(name).unwrap_or(fallback)
    }

    /// Sets `name` to `value` (already decoded), checking finiteness and range; integer
    /// parameters are rounded. Returns the stored value.
    pub fn set(&mut self, name: &str, value: f64) -> Result<f64, ParamSetError> {
        let i = self
            .index_of(name)
            .ok_or_else(|| ParamSetError::Unknown(name.to_string()))?;
        if !value.is_finite() {
            return Err(ParamSetError::NotFinite(name.to_string()));
        }
        let d = &self.defs[i];
        let v = if d.kind.is_int() {
            value.round()
        } else {
            value
        };
        if v < d.min || v > d.max {
            return Err(ParamSetError::OutOfRange {
                name: name.to_string(),
                value: v,
                min: d.min,
                max: d.max,
            });
        }
        self.values[i] = v;
        Ok(v)
    }

    /// The float on the wire for parameter `i` (PX4: bytewise for integers; ArduPilot: cast).
    pub fn encode(&self, i: usize) -> f32 {
        let v = self.values[i];
        match (self.personality, self.defs[i].kind.is_int()) {
            (Personality::Px4, true) => f32::from_bits((v as i32) as u32),
            _ => v as f32,
        }
    }

    /// Decodes a wire float for parameter `i`.
    fn decode(&self, i: usize, wire: f32) -> f64 {
        match (self.personality, self.defs[i].kind.is_int()) {
            (Personality::Px4, true) => f64::from(wire.to_bits() as i32),
            _ => f64::from(wire),
        }
    }

    /// PARAM_VALUE for parameter `i`.
    pub fn value_msg(&self, i: usize) -> MavMessage {
        MavMessage::PARAM_VALUE(PARAM_VALUE_DATA {
            param_value: self.encode(i),
            param_count: self.defs.len() as u16,
            param_index: i as u16,
            param_id: self.defs[i].name.into(),
            param_type: self.defs[i].kind.mav_type(),
        })
    }

    /// PARAM_REQUEST_LIST: every parameter.
    pub fn on_request_list(&self) -> Vec<MavMessage> {
        (0..self.defs.len()).map(|i| self.value_msg(i)).collect()
    }

    /// PARAM_REQUEST_READ: by name when `index` is −1, else by index. `Err(text)` when the
    /// parameter does not exist (the text is the PX4 STATUSTEXT; ArduPilot stays silent).
    pub fn on_request_read(
        &self,
        id: &mavlink::types::CharArray<16>,
        index: i16,
    ) -> Result<MavMessage, String> {
        let i = if index < 0 {
            let name = name_of(id);
            self.index_of(&name)
                .ok_or_else(|| format!("[pm] unknown param: {name}"))?
        } else {
            let i = index as usize;
            if i >= self.defs.len() {
                return Err(format!("[pm] unknown param index: {index}"));
            }
            i
        };
        Ok(self.value_msg(i))
    }

    /// PARAM_SET: `Ok((index, old, new))` when stored; `Err((echo, error))` otherwise, where
    /// `echo` is the index of the parameter whose unchanged value the personality answers a
    /// refused write with ([`Params::value_msg`]), if it does.
    pub fn on_set(
        &mut self,
        d: &mavlink::dialects::ardupilotmega::PARAM_SET_DATA,
    ) -> Result<(usize, f64, f64), (Option<usize>, ParamSetError)> {
        let name = name_of(&d.param_id);
        let px4 = self.personality == Personality::Px4;
        let Some(i) = self.index_of(&name) else {
            return Err((None, ParamSetError::Unknown(name)));
        };
        if px4 && d.param_type != self.defs[i].kind.mav_type() {
            return Err((Some(i), ParamSetError::TypeMismatch(name)));
        }
        let value = self.decode(i, d.param_value);
        let old = self.values[i];
        match self.set(&name, value) {
            Ok(v) => Ok((i, old, v)),
            Err(e @ ParamSetError::NotFinite(_)) if !px4 => Err((None, e)),
            Err(e) => Err((Some(i), e)),
        }
    }
}

impl std::fmt::Display for ParamSetError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ParamSetError::Unknown(n) => write!(f, "[pm] unknown param: {n}"),
            ParamSetError::NotFinite(n) => write!(f, "Param {n}: value not finite"),
            ParamSetError::TypeMismatch(n) => write!(f, "[pm] param type mismatch: {n}"),
            ParamSetError::OutOfRange {
                name,
                value,
                min,
                max,
            } => write!(f, "Param {name}={value} out of range [{min}, {max}]"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::ardupilotmega::PARAM_SET_DATA;

    fn set_msg(name: &str, value: f32, t: MavParamType) -> PARAM_SET_DATA {
        PARAM_SET_DATA {
            param_value: value,
            target_system: 1,
            target_component: 1,
            param_id: name.into(),
            param_type: t,
        }
    }

    /// PARAM_SET of `name` to `value` as a REAL32 (what a ground station sends for a float).
    fn set_real(
        t: &mut Params,
        name: &str,
        value: f32,
    ) -> Result<(usize, f64, f64), (Option<usize>, ParamSetError)> {
        t.on_set(&set_msg(name, value, MavParamType::MAV_PARAM_TYPE_REAL32))
    }

    #[test]
    fn names_fit_and_defaults_are_in_range() {
        for p in [Personality::Px4, Personality::ArduPilot] {
            let t = Params::new(p, 5.0, 15.0);
            assert!(t.len() >= 8);
            for d in t.defs() {
                assert!(d.name.len() <= 16, "{}", d.name);
                assert!(d.min <= d.default && d.default <= d.max, "{}", d.name);
            }
            let names: Vec<_> = t.defs().iter().map(|d| d.name).collect();
            let mut sorted = names.clone();
            sorted.sort();
            assert_eq!(names, sorted);
        }
    }

    #[test]
    fn px4_bytewise_ints_and_type_and_range_checks() {
        let mut t = Params::new(Personality::Px4, 5.0, 30.0);
        let i = t.defs().iter().position(|d| d.name == "GF_ACTION").unwrap();
        assert_eq!(t.encode(i).to_bits(), 2);
        // INT32 3 sent bytewise.
        let ok = t.on_set(&set_msg(
            "GF_ACTION",
            f32::from_bits(3),
            MavParamType::MAV_PARAM_TYPE_INT32,
        ));
        assert_eq!(ok, Ok((i, 2.0, 3.0)));
        // Wrong type: refused, old value echoed.
        let r = set_real(&mut t, "GF_ACTION", 5.0);
        let Err((Some(j), ParamSetError::TypeMismatch(_))) = r else {
            panic!("{r:?}")
        };
        let MavMessage::PARAM_VALUE(v) = t.value_msg(j) else {
            unreachable!()
        };
        assert_eq!(v.param_value.to_bits(), 3);
        // Out of range.
        let r = set_real(&mut t, "MPC_XY_CRUISE", 50.0);
        assert!(matches!(
            r,
            Err((Some(_), ParamSetError::OutOfRange { .. }))
        ));
        assert_eq!(t.get("MPC_XY_CRUISE"), Some(5.0));
        // Unknown: no PARAM_VALUE.
        let r = set_real(&mut t, "NOPE", 1.0);
        assert!(matches!(r, Err((None, ParamSetError::Unknown(_)))));
    }

    #[test]
    fn ardupilot_casts_ignores_type_and_drops_nan() {
        let mut t = Params::new(Personality::ArduPilot, 5.0, 15.0);
        let r = set_real(&mut t, "FENCE_ENABLE", 1.0);
        assert!(r.is_ok());
        assert_eq!(t.get("FENCE_ENABLE"), Some(1.0));
        let i = t.defs().iter().position(|d| d.name == "RTL_ALT").unwrap();
        assert_eq!(t.encode(i), 1500.0);
        let r = set_real(&mut t, "WPNAV_SPEED", f32::NAN);
        assert!(matches!(r, Err((None, ParamSetError::NotFinite(_)))));
        let r = set_real(&mut t, "FENCE_RADIUS", 5.0);
        assert!(matches!(
            r,
            Err((Some(_), ParamSetError::OutOfRange { .. }))
        ));
        let read = t.on_request_read(&"WPNAV_RADIUS".into(), -1).unwrap();
        let MavMessage::PARAM_VALUE(v) = read else {
            panic!()
        };
        assert_eq!((v.param_value, v.param_count as usize), (200.0, t.len()));
        assert!(t.on_request_read(&"".into(), t.len() as i16).is_err());
        let by_index = t.on_request_read(&"".into(), v.param_index as i16).unwrap();
        assert_eq!(by_index, MavMessage::PARAM_VALUE(v));
    }
}
