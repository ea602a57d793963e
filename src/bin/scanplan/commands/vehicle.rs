//! The subcommands that talk to a vehicle: `upload`, `fly`, `stream` and
//! `mission clear | set-current`.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use anyhow::Result;
use mavlink::dialects::ardupilotmega::MavMissionType;

use scanplan::flight;
use scanplan::frames::AltitudeFrame;
use scanplan::link::offboard::StreamConfig;
use scanplan::link::{signing, Link, LinkConfig};

use crate::args::{FlightSource, FlyArgs, LinkArgs, MissionAction, StreamArgs, UploadArgs};

/// Set by Ctrl-C while streaming: the streamer stops and the vehicle holds.
static STOP: AtomicBool = AtomicBool::new(false);

/// `scanplan upload`.
pub fn upload(args: UploadArgs) -> Result<()> {
    run_upload(&args.source, &args.link).map(|_| ())
}

/// `scanplan fly`.
pub fn fly(args: FlyArgs) -> Result<()> {
    let (mut l, p) = run_upload(&args.source, &args.link)?;
    flight::fly(&mut l, Duration::from_secs(60))?;
    println!("armed; mission started");
    if args.watch {
        let r = l.monitor_mission(&p.items, Duration::from_secs(3600), Duration::from_secs(3))?;
        println!(
            "mission flown: {} of {} items reached, {} images reported, {} in {:.1} s",
            r.reached.len(),
            p.items.len(),
            r.images,
            if r.landed {
                "landed and disarmed"
            } else {
                "holding at the end"
            },
            r.elapsed_s
        );
    }
    Ok(())
}

/// `scanplan stream`.
pub fn stream(args: StreamArgs) -> Result<()> {
    let StreamArgs {
        source,
        link,
        global,
        at_end,
    } = args;
    link.link_config()?; // a bad signing key should not wait for a plan
    let (traj, o, _, guard) = source.build()?;
    print!("{}", flight::gate(&traj, &guard)?);
    let mut l = link.open()?;
    let cfg = StreamConfig {
        global: global.then_some(AltitudeFrame::Relative),
        end: at_end,
        ..StreamConfig::default()
    };
    install_ctrl_c();
    let r = flight::stream(
        &mut l,
        &traj,
        &guard,
        &o,
        Duration::from_secs(60),
        &cfg,
        &STOP,
    )?;
    if r.interrupted {
        println!("interrupted (Ctrl-C): vehicle told to {at_end:?}");
    }
    println!(
        "streamed {} setpoints; {} of {} camera triggers and {} of {} gimbal commands accepted",
        r.setpoints_sent, r.captures_accepted, r.captures_sent, r.gimbal_accepted, r.gimbal_sent
    );
    println!("{}", serde_json::to_string_pretty(&r)?);
    Ok(())
}

/// `scanplan mission clear | set-current`.
pub fn mission(action: MissionAction) -> Result<()> {
    match action {
        MissionAction::Clear { link, fence } => {
            let mut l = link.open()?;
            l.clear(MavMissionType::MAV_MISSION_TYPE_MISSION)?;
            if fence {
                l.clear(MavMissionType::MAV_MISSION_TYPE_FENCE)?;
            }
            let n = l.download(MavMissionType::MAV_MISSION_TYPE_MISSION)?.len();
            println!(
                "mission cleared{}; the vehicle now holds {n} mission items{}",
                if fence { " (and the fence)" } else { "" },
                if n == 1 {
                    " (ArduPilot keeps its home as item 0)"
                } else {
                    ""
                }
            );
        }
        MissionAction::SetCurrent { seq, link } => {
            let mut l = link.open()?;
            let n = l.download(MavMissionType::MAV_MISSION_TYPE_MISSION)?.len();
            if usize::from(seq) >= n {
                anyhow::bail!(
                    "mission set-current {seq}: the vehicle holds {n} items (0..={})",
                    n.saturating_sub(1)
                );
            }
            l.set_current(seq)?;
            println!("item {seq} of {n} is current");
        }
    }
    Ok(())
}

/// Builds what `source` flies, uploads its mission (and fence) and verifies
/// it by download; returns the link and the uploaded plan.
fn run_upload(
    source: &FlightSource,
    link: &LinkArgs,
) -> Result<(Link, scanplan::mavlink_out::MissionPlan)> {
    // The link settings (a signing key file) first: cheap, and a bad key
    // should not wait for a plan.
    let link_cfg = link.link_config()?;
    let (traj, out, mc, mut guard) = source.build()?;
    guard.home_tolerance_m = link.home_tolerance_m();
    let (l, p, summary) = flight::upload(
        &link.connect,
        link_cfg,
        link.sysid,
        Duration::from_secs_f64(link.wait_s),
        &traj,
        out.frame,
        &mc,
        &guard,
    )?;
    if summary.fence_items > 0 {
        println!("uploaded and verified {} fence items", summary.fence_items);
    }
    println!(
        "uploaded and verified {} items to system {} ({:?}) in {:.2} s; mission path within {:.2} m of the trajectory",
        summary.items, summary.sysid, summary.flavour, summary.elapsed_s, p.max_deviation_m
    );
    Ok((l, p))
}

impl LinkArgs {
    fn home_tolerance_m(&self) -> Option<f64> {
        (!self.no_home_check).then_some(self.home_tolerance_m)
    }

    /// Connects and discovers the vehicle.
    fn open(&self) -> Result<Link> {
        let mut l = Link::connect_with(&self.connect, self.link_config()?)?;
        l.discover(self.sysid, Duration::from_secs_f64(self.wait_s))?;
        Ok(l)
    }

    fn link_config(&self) -> Result<LinkConfig> {
        let mut cfg = LinkConfig::default();
        if let Some(p) = &self.signing_key {
            let key = signing::load_key(p)?;
            cfg.signing = Some(signing::LinkSigning {
                link_id: self.signing_link_id,
                ..signing::LinkSigning::new(key)
            });
        }
        Ok(cfg)
    }
}

extern "C" fn on_sigint(_: libc::c_int) {
    // Storing to an atomic is async-signal-safe.
    STOP.store(true, Ordering::Relaxed);
}

fn install_ctrl_c() {
    // SAFETY: the handler only stores to a static atomic.
    unsafe {
        libc::signal(
            libc::SIGINT,
            on_sigint as extern "C" fn(libc::c_int) as libc::sighandler_t,
        );
    }
}
