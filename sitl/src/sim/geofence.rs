//! Geofence enforcement on the vehicle: which fences are active (per personality and
//! parameters), the breach check each physics step while airborne, and the breach action.
//!
//! PX4: uploaded zones are always enforced; GF_MAX_HOR_DIST / GF_MAX_VER_DIST (0 = off) add
//! distance / altitude limits; GF_ACTION 0 none, 1 warning, 2 hold (AUTO.LOITER), 3 RTL,
//! 4 flight termination (motors off), 5 land.
//! ArduPilot: nothing is enforced unless FENCE_ENABLE = 1; FENCE_TYPE bits select max altitude
//! (1, FENCE_ALT_MAX), circle around home (2, FENCE_RADIUS) and the uploaded zones (4);
//! FENCE_ACTION 0 report only, 1 RTL, 2 land, 3 / 5 SmartRTL (emulated as RTL), 4 brake
//! (emulated as LOITER).
//!
//! A breach triggers once when the vehicle crosses out of the allowed region (STATUSTEXT, a
//! `fence_breach` log event, the action); it re-arms when the vehicle is back inside.
use mavlink::dialects::ardupilotmega::MavSeverity;

use super::Sim;
use crate::fence::{self, Breach, Limits};
use crate::personality::{FlightMode, Personality};

/// What the vehicle does on a breach.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FenceAction {
    /// Nothing at all.
    None,
    /// Announce only.
    Report,
    /// Switch to Hold / LOITER.
    Hold,
    /// Return to launch.
    Rtl,
    /// Land where it is.
    Land,
    /// Motors off.
    Terminate,
}

impl Sim {
    /// Recompiles the fence zones after the fence list changed.
    pub(super) fn fence_reload(&mut self) {
        let items = &self
            .missions
            .store(mavlink::dialects::ardupilotmega::MavMissionType::MAV_MISSION_TYPE_FENCE)
            .items;
        // The list was validated when it was stored; a failure here leaves no zones.
        self.fence_zones = fence::compile(items, &self.origin).unwrap_or_default();
        self.fence_breached = None;
    }

    /// The active limits and the breach action from the parameters.
    pub fn fence_config(&self) -> (Limits, FenceAction) {
        let p = &self.params;
        let pos = |v: f64| (v > 0.0).then_some(v);
        match self.cfg.personality {
            Personality::Px4 => {
                let action = match p.get_or("GF_ACTION", 2.0) as i32 {
                    0 => FenceAction::None,
                    1 => FenceAction::Report,
                    3 => FenceAction::Rtl,
                    4 => FenceAction::Terminate,
                    5 => FenceAction::Land,
                    _ => FenceAction::Hold,
                };
                let limits = Limits {
                    max_alt_m: pos(p.get_or("GF_MAX_VER_DIST", 0.0)),
                    max_dist_m: pos(p.get_or("GF_MAX_HOR_DIST", 0.0)),
                    zones: true,
                };
                (limits, action)
            }
            Personality::ArduPilot => {
                if p.get_or("FENCE_ENABLE", 0.0) < 0.5 {
                    return (Limits::default(), FenceAction::None);
                }
                let ty = p.get_or("FENCE_TYPE", 7.0) as i32;
                let action = match p.get_or("FENCE_ACTION", 1.0) as i32 {
                    0 => FenceAction::Report,
                    2 => FenceAction::Land,
                    4 => FenceAction::Hold,
                    _ => FenceAction::Rtl,
                };
                let limits = Limits {
                    max_alt_m: (ty & 1 != 0).then(|| p.get_or("FENCE_ALT_MAX", 100.0)),
                    max_dist_m: (ty & 2 != 0).then(|| p.get_or("FENCE_RADIUS", 300.0)),
                    zones: ty & 4 != 0,
                };
                (limits, action)
            }
        }
    }

    /// Breach check; called every physics step.
    pub(super) fn check_fence(&mut self) {
        if !(self.armed && self.airborne) {
            self.fence_breached = None;
            return;
        }
        let (limits, action) = self.fence_config();
        if action == FenceAction::None {
            return;
        }
        let pos = self.pos();
        let breach = fence::check(self.cfg.personality, &self.fence_zones, &limits, &pos);
        match (breach, self.fence_breached) {
            (None, _) => self.fence_breached = None,
            (Some(_), Some(_)) => {}
            (Some(b), None) => {
                self.fence_breached = Some(b);
                self.fence_act(b, action);
            }
        }
    }

    fn fence_act(&mut self, b: Breach, action: FenceAction) {
        let p = self.pos();
        self.event(
            "fence_breach",
            format!(
                "{} n={:.2} e={:.2} alt={:.2} action={action:?}",
                b.name(),
                p.x,
                p.y,
                -p.z
            ),
        );
        let (text, mode) = match (self.cfg.personality, action) {
            (Personality::Px4, FenceAction::Hold) => {
                ("Geofence violated: holding", Some(FlightMode::Hold))
            }
            (Personality::Px4, FenceAction::Rtl) => {
                ("Geofence violated: RTL", Some(FlightMode::Rtl))
            }
            (Personality::Px4, FenceAction::Land) => {
                ("Geofence violated: landing", Some(FlightMode::Land))
            }
            (Personality::Px4, FenceAction::Terminate) => {
                ("Geofence violated: flight termination", None)
            }
            (Personality::Px4, _) => ("Geofence violated", None),
            (_, FenceAction::Hold) => ("Fence Breached: brake (LOITER)", Some(FlightMode::Hold)),
            (_, FenceAction::Rtl) => ("Fence Breached: RTL", Some(FlightMode::Rtl)),
            (_, FenceAction::Land) => ("Fence Breached: LAND", Some(FlightMode::Land)),
            (_, _) => ("Fence Breached", None),
        };
        let text = format!("{text} ({})", b.name());
        self.statustext(MavSeverity::MAV_SEVERITY_CRITICAL, &text);
        if let Some(m) = mode {
            if self.mode != m {
                self.enter_mode(m);
            }
        } else if action == FenceAction::Terminate {
            self.disarm("flight termination (geofence)");
        }
    }
}
