//! Soak (issue 8): two in-process emulators — one `udpin` with four UDP clients, one `tcpin`
//! with a TCP client — driven for a bounded time at a high message rate: heartbeats, a
//! closed-loop command flood (each client keeps one COMMAND_LONG outstanding and sends the
//! next the moment it is answered) and repeated mission downloads. Checks that every request
//! is answered, the emulators keep running, and memory stays flat; prints COMMAND_ACK latency
//! percentiles and RSS before/after.
//!
//! `udpin` answers the most recent sender (one partner per port, like the firmwares' UDP
//! links), so the UDP clients share their replies the way a router would: every received
//! message that carries a `target_system` is delivered to the mailbox of that system id.
use std::collections::{HashMap, VecDeque};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

use mavlink::dialects::ardupilotmega::*;
use mavlink::{MavHeader, Message};
use scanplan_sitl::server::{ListenAddr, Server, ServerConfig};
use scanplan_sitl::sim::{Sim, SimConfig};
use scanplan_sitl::Personality;

use crate::support::{
    command, gcs_heartbeat, item, mission_count, port_of, serve, tcp_client, udp_client, Conn, GCS,
};

#[derive(Default)]
struct Mailboxes {
    boxes: Mutex<HashMap<u8, VecDeque<(Instant, MavMessage)>>>,
    cv: Condvar,
    telemetry: AtomicU64,
}

impl Mailboxes {
    fn deliver(&self, m: MavMessage) {
        match m.target_system_id() {
            Some(ts) => {
                let mut b = self.boxes.lock().unwrap();
                b.entry(ts).or_default().push_back((Instant::now(), m));
                self.cv.notify_all();
            }
            None => {
                self.telemetry.fetch_add(1, Ordering::Relaxed);
            }
        }
    }

    /// Waits up to `timeout` for a message to `sysid` matching `pred`; drops others.
    fn wait<T>(
        &self,
        sysid: u8,
        timeout: Duration,
        mut pred: impl FnMut(&MavMessage) -> Option<T>,
    ) -> Option<(Instant, T)> {
        let end = Instant::now() + timeout;
        let mut b = self.boxes.lock().unwrap();
        loop {
            if let Some(q) = b.get_mut(&sysid) {
                while let Some((t, m)) = q.pop_front() {
                    if let Some(x) = pred(&m) {
                        return Some((t, x));
                    }
                }
            }
            let now = Instant::now();
            if now >= end {
                return None;
            }
            b = self.cv.wait_timeout(b, end - now).unwrap().0;
        }
    }
}

fn rss_kb() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find_map(|l| l.strip_prefix("VmRSS:"))
                .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        })
        .unwrap_or(0)
}

fn header(sysid: u8, seq: u8) -> MavHeader {
    MavHeader {
        system_id: u32::from(sysid),
        sequence: seq,
        ..GCS
    }
}

fn mission_sim(p: Personality, n: u16) -> Sim {
    let mut sim = Sim::new(SimConfig::new(p));
    let h = header(250, 0);
    sim.handle(
        &mission_count(n, MavMissionType::MAV_MISSION_TYPE_MISSION),
        &h,
    );
    for seq in 0..n {
        let g = sim
            .origin()
            .to_geo(&nalgebra::Vector3::new(f64::from(seq) * 3.0, 0.0, 0.0));
        let command = if seq == 0 {
            MavCmd::MAV_CMD_NAV_TAKEOFF
        } else {
            MavCmd::MAV_CMD_NAV_WAYPOINT
        };
        let out = sim.handle(
            &MavMessage::MISSION_ITEM_INT(item(
                seq,
                command,
                MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                [0.0; 4],
                g.lat_deg_e7(),
                g.lon_deg_e7(),
                10.0,
            )),
            &h,
        );
        if seq + 1 == n {
            assert!(out.iter().any(|m| matches!(m, MavMessage::MISSION_ACK(a)
                if a.mavtype == MavMissionResult::MAV_MISSION_ACCEPTED)));
        }
    }
    sim
}

#[derive(Default, Debug)]
struct ClientStats {
    latencies_s: Vec<f64>,
    commands: u64,
    unanswered: u64,
    downloads: u64,
    failed_downloads: u64,
    sent: u64,
}

/// One GCS: heartbeats at 50 Hz, a closed-loop command flood, a mission download every 0.5 s.
fn client_loop(
    conn: Conn,
    mail: Arc<Mailboxes>,
    sysid: u8,
    n_items: u16,
    until: Instant,
) -> ClientStats {
    let mut st = ClientStats::default();
    let mut seq: u8 = 0;
    let mut send = |m: &MavMessage, st: &mut ClientStats| {
        seq = seq.wrapping_add(1);
        if conn.send(&header(sysid, seq), m).is_ok() {
            st.sent += 1;
        }
    };
    let hb = gcs_heartbeat();
    let cmds = [
        (
            MavCmd::MAV_CMD_REQUEST_MESSAGE,
            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        ),
        (
            MavCmd::MAV_CMD_DO_SET_SERVO,
            [1.0, 1500.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        ),
        (
            MavCmd::MAV_CMD_DO_CHANGE_SPEED,
            [1.0, 4.0, -1.0, 0.0, 0.0, 0.0, 0.0],
        ),
        (
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
            [33.0, 100_000.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        ),
    ];
    let mut next_hb = Instant::now();
    let mut next_download = Instant::now();
    let mut k = 0usize;
    while Instant::now() < until {
        if Instant::now() >= next_hb {
            send(&hb, &mut st);
            next_hb += Duration::from_millis(20);
        }
        if Instant::now() >= next_download {
            next_download += Duration::from_millis(500);
            st.downloads += 1;
            if !download(&mut send, &mut st, &mail, sysid, n_items) {
                st.failed_downloads += 1;
            }
        }
        let (cmd, mut p) = cmds[k % cmds.len()];
        k += 1;
        p[1] += (k % 7) as f32; // vary: not a duplicate of the previous one
        let m = command(p, cmd);
        let t0 = Instant::now();
        send(&m, &mut st);
        st.commands += 1;
        let got = mail.wait(sysid, Duration::from_secs(3), |r| match r {
            MavMessage::COMMAND_ACK(a) if a.command == cmd => Some(()),
            _ => None,
        });
        match got {
            Some((t, ())) => st.latencies_s.push((t - t0).as_secs_f64()),
            None => st.unanswered += 1,
        }
    }
    st
}

fn download(
    send: &mut impl FnMut(&MavMessage, &mut ClientStats),
    st: &mut ClientStats,
    mail: &Mailboxes,
    sysid: u8,
    n_items: u16,
) -> bool {
    let t = MavMissionType::MAV_MISSION_TYPE_MISSION;
    send(
        &MavMessage::MISSION_REQUEST_LIST(MISSION_REQUEST_LIST_DATA {
            target_system: 1,
            target_component: 1,
            mission_type: t,
        }),
        st,
    );
    let Some((_, count)) = mail.wait(sysid, Duration::from_secs(3), |m| match m {
        MavMessage::MISSION_COUNT(c) => Some(c.count),
        _ => None,
    }) else {
        return false;
    };
    if count != n_items {
        return false;
    }
    for seq in 0..count {
        send(
            &MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
                seq,
                target_system: 1,
                target_component: 1,
                mission_type: t,
            }),
            st,
        );
        let ok = mail.wait(sysid, Duration::from_secs(3), |m| match m {
            MavMessage::MISSION_ITEM_INT(i) if i.seq == seq => Some(()),
            _ => None,
        });
        if ok.is_none() {
            return false;
        }
    }
    send(
        &MavMessage::MISSION_ACK(MISSION_ACK_DATA {
            target_system: 1,
            target_component: 1,
            mavtype: MavMissionResult::MAV_MISSION_ACCEPTED,
            mission_type: t,
            opaque_id: 0,
        }),
        st,
    );
    true
}

fn spawn_receiver(
    conn: Conn,
    mail: Arc<Mailboxes>,
    stop: Arc<AtomicBool>,
) -> std::thread::JoinHandle<()> {
    std::thread::spawn(move || {
        while !stop.load(Ordering::Relaxed) {
            match conn.try_recv() {
                Ok((_, m)) => mail.deliver(m),
                Err(_) => std::thread::sleep(Duration::from_micros(500)),
            }
        }
    })
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

#[test]
fn soak_four_udp_clients_and_one_tcp_client() {
    let soak_s: f64 = std::env::var("SITL_SOAK_S")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(10.0);
    const N_ITEMS: u16 = 20;
    let stop = Arc::new(AtomicBool::new(false));
    let mut servers = Vec::new();
    let mut urls = Vec::new();
    for (listen, p) in [
        ("udpin:127.0.0.1:0", Personality::Px4),
        ("tcpin:127.0.0.1:0", Personality::ArduPilot),
    ] {
        let la: ListenAddr = listen.parse().unwrap();
        let srv = Server::bind(ServerConfig::new(la), mission_sim(p, N_ITEMS)).expect("bind");
        urls.push(srv.local_url());
        servers.push(serve(srv, stop.clone()));
    }
    let (udp_port, tcp_port) = (port_of(&urls[0]), port_of(&urls[1]));
    let mut conns: Vec<(Conn, u8)> = (0..4u8).map(|i| (udp_client(udp_port), 200 + i)).collect();
    conns.push((tcp_client(tcp_port), 210));
    let udp_mail = Arc::new(Mailboxes::default());
    let tcp_mail = Arc::new(Mailboxes::default());
    let recv_stop = Arc::new(AtomicBool::new(false));
    let mut receivers = Vec::new();
    for (i, (c, _)) in conns.iter().enumerate() {
        let mail = if i < 4 {
            udp_mail.clone()
        } else {
            tcp_mail.clone()
        };
        receivers.push(spawn_receiver(c.clone(), mail, recv_stop.clone()));
    }
    // Warm up (allocations of the first exchanges), then measure.
    let warm_until = Instant::now() + Duration::from_secs(1);
    // Every client until `until`, each on its own thread: (system id, stats).
    let run_clients = |until: Instant| -> Vec<(u8, ClientStats)> {
        let clients: Vec<_> = conns
            .iter()
            .map(|(c, id)| {
                let (c, id) = (c.clone(), *id);
                let mail = if id < 210 {
                    udp_mail.clone()
                } else {
                    tcp_mail.clone()
                };
                std::thread::spawn(move || (id, client_loop(c, mail, id, N_ITEMS, until)))
            })
            .collect();
        clients.into_iter().map(|h| h.join().unwrap()).collect()
    };
    run_clients(warm_until);
    let rss_before = rss_kb();
    let t_start = Instant::now();
    let until = t_start + Duration::from_secs_f64(soak_s);
    let results = run_clients(until);
    let wall_s = t_start.elapsed().as_secs_f64();
    let rss_after = rss_kb();
    stop.store(true, Ordering::Relaxed);
    recv_stop.store(true, Ordering::Relaxed);
    for r in receivers {
        r.join().unwrap();
    }
    let summaries: Vec<_> = servers
        .into_iter()
        .map(|s| s.join().expect("server thread").expect("server run"))
        .collect();

    let mut all: Vec<f64> = results
        .iter()
        .flat_map(|(_, s)| s.latencies_s.clone())
        .collect();
    all.sort_by(f64::total_cmp);
    let commands: u64 = results.iter().map(|(_, s)| s.commands).sum();
    let unanswered: u64 = results.iter().map(|(_, s)| s.unanswered).sum();
    let downloads: u64 = results.iter().map(|(_, s)| s.downloads).sum();
    let failed: u64 = results.iter().map(|(_, s)| s.failed_downloads).sum();
    let sent: u64 = results.iter().map(|(_, s)| s.sent).sum();
    eprintln!(
        "SOAK {wall_s:.1} s, 4 UDP + 1 TCP clients: {sent} messages sent ({:.0}/s), {commands} commands \
         ({:.0}/s), {unanswered} unanswered; {downloads} mission downloads of {N_ITEMS} items, {failed} failed; \
         COMMAND_ACK latency p50 {:.2} ms p99 {:.2} ms max {:.2} ms; RSS {rss_before} kB -> {rss_after} kB; \
         telemetry received udp {} tcp {}; server summaries {:?}",
        sent as f64 / wall_s,
        commands as f64 / wall_s,
        percentile(&all, 0.5) * 1e3,
        percentile(&all, 0.99) * 1e3,
        all.last().copied().unwrap_or(f64::NAN) * 1e3,
        udp_mail.telemetry.load(Ordering::Relaxed),
        tcp_mail.telemetry.load(Ordering::Relaxed),
        summaries.iter().map(|s| (s.received, s.sent)).collect::<Vec<_>>(),
    );
    for (id, s) in &results {
        assert!(s.commands > 10, "client {id} barely ran: {s:?}");
        assert!(s.downloads > 0, "client {id} downloaded nothing");
    }
    assert_eq!(unanswered, 0, "every command is answered");
    assert_eq!(failed, 0, "every mission download completes");
    // Memory steady: a leak at this message rate would grow by far more than this.
    assert!(
        rss_after < rss_before + 64 * 1024,
        "RSS grew from {rss_before} kB to {rss_after} kB"
    );
}
