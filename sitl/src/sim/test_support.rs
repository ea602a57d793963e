//! Set-up shared by the vehicle's unit tests (`tests`, `robust_tests` and
//! `mission_rules`'s) and, through `#[path]`, by the integration tests
//! (`tests/it/support.rs`): the ground station's header and the messages and
//! mission items they all build the same way. It uses nothing but `mavlink`, so
//! that both kinds of test crate can compile it.
use mavlink::dialects::ardupilotmega::*;
use mavlink::MavHeader;

/// The ground station's header: system 255, component 190 (MAV_COMP_ID_MISSIONPLANNER).
pub const GCS: MavHeader = MavHeader {
    system_id: 255,
    component_id: 190,
    sequence: 0,
};

/// A COMMAND_LONG to system 1, component 1 with `confirmation`.
pub fn command_long(command: MavCmd, p: [f32; 7], confirmation: u8) -> MavMessage {
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1: p[0],
        param2: p[1],
        param3: p[2],
        param4: p[3],
        param5: p[4],
        param6: p[5],
        param7: p[6],
        command,
        target_system: 1,
        target_component: 1,
        confirmation,
    })
}

/// A MISSION_COUNT of `count` items of type `t` to system 1, component 1.
pub fn mission_count(count: u16, t: MavMissionType) -> MavMessage {
    MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
        count,
        target_system: 1,
        target_component: 1,
        mission_type: t,
        opaque_id: 0,
    })
}

/// A mission item to system 1, component 1, of the mission (not fence or rally).
pub fn item(
    seq: u16,
    command: MavCmd,
    frame: MavFrame,
    p: [f32; 4],
    x: i32,
    y: i32,
    z: f32,
) -> MISSION_ITEM_INT_DATA {
    MISSION_ITEM_INT_DATA {
        param1: p[0],
        param2: p[1],
        param3: p[2],
        param4: p[3],
        x,
        y,
        z,
        seq,
        command,
        target_system: 1,
        target_component: 1,
        frame,
        current: 0,
        autocontinue: 1,
        mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
    }
}
