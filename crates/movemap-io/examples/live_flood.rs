//! Issue 19's live robustness check: a good Live Link Face stream at 60 fps
//! and 1,000 malformed datagrams a second (truncated, oversized, random,
//! wrong version) sent to one receiver on loopback for 10 seconds; prints
//! how many good frames arrived, in order and intact, and how many bad
//! datagrams were dropped.
//!
//! `cargo run --release -p movemap-io --example live_flood [SECONDS]`

use std::net::UdpSocket;
use std::time::{Duration, Instant};

use movemap_io::live::{live_link_datagram, LiveReceiver, LiveSource};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let seconds: f64 = std::env::args()
        .nth(1)
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(10.0);
    let receiver = LiveReceiver::start(LiveSource::LiveLinkFace, "127.0.0.1:0".parse()?)?;
    let to = receiver.local_addr();
    let flood = std::thread::spawn(move || -> std::io::Result<u64> {
        let bad = UdpSocket::bind("127.0.0.1:0")?;
        let started = Instant::now();
        let mut sent = 0u64;
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        while started.elapsed().as_secs_f64() < seconds {
            // 1,000 a second: one every millisecond.
            let due = Duration::from_micros(sent * 1000);
            if let Some(wait) = due.checked_sub(started.elapsed()) {
                std::thread::sleep(wait);
            }
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            let junk: Vec<u8> = match sent % 4 {
                0 => live_link_datagram("bad", 0, &[0.5; 61])[..120].to_vec(),
                1 => vec![6u8; 1500],
                2 => (0..300).map(|i| (seed >> (i % 56)) as u8).collect(),
                _ => {
                    let mut d = live_link_datagram("bad", 0, &[0.5; 61]);
                    d[0] = 7;
                    d
                }
            };
            bad.send_to(&junk, to)?;
            sent += 1;
        }
        Ok(sent)
    });
    let good = UdpSocket::bind("127.0.0.1:0")?;
    let started = Instant::now();
    let mut frames = 0i32;
    let mut seen = Vec::new();
    let mut values = vec![0.0f32; 61];
    while started.elapsed().as_secs_f64() < seconds {
        let due = Duration::from_secs_f64(f64::from(frames) / 60.0);
        if let Some(wait) = due.checked_sub(started.elapsed()) {
            std::thread::sleep(wait);
        }
        values[17] = (frames % 1000) as f32 / 1000.0;
        good.send_to(&live_link_datagram("good", frames, &values), to)?;
        frames += 1;
        seen.extend(receiver.take_recorded());
    }
    let bad_sent = flood.join().map_err(|_| "flood thread panicked")??;
    std::thread::sleep(Duration::from_millis(200));
    seen.extend(receiver.take_recorded());
    let intact = seen
        .iter()
        .enumerate()
        .filter(|(k, f)| f.weights[17] == (*k as i32 % 1000) as f32 / 1000.0)
        .count();
    let (stats, _) = receiver.stats();
    println!(
        "{seconds} s: good frames sent {frames}, received {} ({intact} in order and intact); bad datagrams sent {bad_sent}, dropped {}",
        seen.len(),
        stats.dropped
    );
    if seen.len() != frames as usize || intact != seen.len() {
        return Err("the good stream was disturbed".into());
    }
    Ok(())
}
