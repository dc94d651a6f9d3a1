//! Live ARKit weights over UDP: Live Link Face's stream and the VMC protocol
//! (OSC), parsed with every size bounded, received on a thread that keeps
//! the newest frame and a bounded record of the frames since the last read.
//!
//! - **Live Link Face** (port 11111): one datagram per frame, big-endian:
//!   packet version (u8, 6), device id and subject name (each an i32 length
//!   and that many bytes, at most 256), the frame time (i32 frame, f32
//!   subframe, i32 rate numerator, i32 denominator), the value count (u8, at
//!   most 61) and that many f32: the 52 shapes in Live Link order
//!   ([`movemap_core::arkit::ARKIT_SHAPES`]), then the head's and eyes'
//!   yaw, pitch and roll on −1…1 for −180°…180°.
//! - **VMC** (port 39539): OSC messages or bundles;
//!   `/VMC/Ext/Blend/Val` (string name, float value) sets one weight,
//!   `/VMC/Ext/Blend/Apply` makes the weights set so far a frame. Other
//!   addresses (bones, root, status) are counted, not used.
//!
//! Datagrams that break the layout are dropped and counted; a good stream
//! beside a flood of bad ones keeps every one of its frames (tested).

use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use movemap_core::arkit::ARKIT_SHAPES;

/// Where live weights come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum LiveSource {
    /// Epic's Live Link Face app (iPhone), UDP.
    LiveLinkFace,
    /// The VMC protocol (OSC over UDP), as VTuber tools send it.
    Vmc,
}

impl LiveSource {
    /// The port the source sends to by default.
    pub fn default_port(self) -> u16 {
        match self {
            LiveSource::LiveLinkFace => 11111,
            LiveSource::Vmc => 39539,
        }
    }

    /// A name for menus and messages.
    pub fn label(self) -> &'static str {
        match self {
            LiveSource::LiveLinkFace => "Live Link Face",
            LiveSource::Vmc => "VMC (OSC)",
        }
    }
}

/// One frame of live weights.
#[derive(Clone, Debug, PartialEq)]
pub struct LiveFrame {
    /// Shape names as the source sent them, one per weight.
    pub names: Arc<[String]>,
    /// One weight per name, as sent (finite).
    pub weights: Vec<f32>,
    /// The head's yaw, pitch and roll in degrees, where the source sends them.
    pub head_deg: Option<[f32; 3]>,
    /// When the datagram that completed the frame arrived.
    pub received: Instant,
}

/// Why a datagram was dropped.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum PacketError {
    /// Shorter than its layout says.
    #[error("truncated: {0}")]
    Truncated(&'static str),
    /// A field outside its bounds.
    #[error("{0}")]
    Bad(String),
}

fn take<'a>(bytes: &mut &'a [u8], n: usize, what: &'static str) -> Result<&'a [u8], PacketError> {
    if bytes.len() < n {
        return Err(PacketError::Truncated(what));
    }
    let (head, tail) = bytes.split_at(n);
    *bytes = tail;
    Ok(head)
}

fn be_i32(bytes: &mut &[u8], what: &'static str) -> Result<i32, PacketError> {
    let b = take(bytes, 4, what)?;
    Ok(i32::from_be_bytes([b[0], b[1], b[2], b[3]]))
}

fn be_f32(bytes: &mut &[u8], what: &'static str) -> Result<f32, PacketError> {
    let b = take(bytes, 4, what)?;
    Ok(f32::from_be_bytes([b[0], b[1], b[2], b[3]]))
}

/// The largest datagram read (VMC bundles of a whole avatar fit easily).
pub const MAX_DATAGRAM: usize = 65_507;
/// Longest device id or subject name in a Live Link packet.
pub const MAX_LIVE_LINK_NAME: usize = 256;
/// Values in a Live Link packet: 52 shapes and 9 angles.
pub const LIVE_LINK_VALUES: usize = 61;
/// Most distinct shape names a VMC frame may carry.
pub const MAX_VMC_SHAPES: usize = 1024;
/// Longest VMC shape name.
pub const MAX_VMC_NAME: usize = 128;

/// A Live Link Face datagram, parsed.
#[derive(Clone, Debug, PartialEq)]
pub struct LiveLinkPacket {
    /// The subject name the app sends.
    pub subject: String,
    /// The frame number of the packet's timecode.
    pub frame: i32,
    /// The 52 shape weights (fewer where the packet has fewer values).
    pub shapes: Vec<f32>,
    /// Head yaw, pitch, roll in degrees, where the packet has them.
    pub head_deg: Option<[f32; 3]>,
}

/// Parses one Live Link Face datagram.
pub fn parse_live_link(datagram: &[u8]) -> Result<LiveLinkPacket, PacketError> {
    let mut b = datagram;
    let version = take(&mut b, 1, "version")?[0];
    if version != 6 {
        return Err(PacketError::Bad(format!("packet version {version}, not 6")));
    }
    let string = |b: &mut &[u8], what: &'static str| -> Result<String, PacketError> {
        let n = be_i32(b, what)?;
        let n = usize::try_from(n)
            .ok()
            .filter(|n| *n <= MAX_LIVE_LINK_NAME)
            .ok_or_else(|| PacketError::Bad(format!("{what} length {n}")))?;
        Ok(String::from_utf8_lossy(take(b, n, what)?).into_owned())
    };
    let _device = string(&mut b, "device id")?;
    let subject = string(&mut b, "subject name")?;
    let frame = be_i32(&mut b, "frame time")?;
    let _subframe = be_f32(&mut b, "frame time")?;
    let _rate = (be_i32(&mut b, "frame rate")?, be_i32(&mut b, "frame rate")?);
    let count = take(&mut b, 1, "value count")?[0] as usize;
    if count > LIVE_LINK_VALUES {
        return Err(PacketError::Bad(format!(
            "{count} values (at most {LIVE_LINK_VALUES})"
        )));
    }
    let mut values = Vec::with_capacity(count);
    for _ in 0..count {
        let v = be_f32(&mut b, "values")?;
        if !v.is_finite() {
            return Err(PacketError::Bad("a value is not finite".into()));
        }
        values.push(v);
    }
    if !b.is_empty() {
        return Err(PacketError::Bad(format!(
            "{} bytes after the values",
            b.len()
        )));
    }
    let shapes_n = count.min(ARKIT_SHAPES.len());
    let head_deg = (count >= ARKIT_SHAPES.len() + 3).then(|| {
        let h = &values[ARKIT_SHAPES.len()..];
        [h[0] * 180.0, h[1] * 180.0, h[2] * 180.0]
    });
    values.truncate(shapes_n);
    Ok(LiveLinkPacket {
        subject,
        frame,
        shapes: values,
        head_deg,
    })
}

/// One OSC message: its address and arguments.
#[derive(Clone, Debug, PartialEq)]
pub enum OscArg {
    /// `s`
    Str(String),
    /// `f`
    Float(f32),
    /// `i`
    Int(i32),
}

fn osc_string(b: &mut &[u8], what: &'static str) -> Result<String, PacketError> {
    let end = b
        .iter()
        .position(|c| *c == 0)
        .ok_or(PacketError::Truncated(what))?;
    if end > MAX_DATAGRAM {
        return Err(PacketError::Bad(format!("{what} too long")));
    }
    let s = std::str::from_utf8(&b[..end])
        .map_err(|_| PacketError::Bad(format!("{what} is not UTF-8")))?
        .to_string();
    // The string, its terminator, padding to a multiple of 4.
    let padded = (end + 4) & !3;
    take(b, padded, what)?;
    Ok(s)
}

/// Calls `message` for every OSC message in `datagram` (a message or a
/// bundle, bundles nested at most 8 deep).
pub fn parse_osc(
    datagram: &[u8],
    message: &mut dyn FnMut(&str, &[OscArg]),
) -> Result<(), PacketError> {
    fn walk(
        b: &[u8],
        depth: usize,
        message: &mut dyn FnMut(&str, &[OscArg]),
    ) -> Result<(), PacketError> {
        if depth > 8 {
            return Err(PacketError::Bad("bundles nested deeper than 8".into()));
        }
        if b.starts_with(b"#bundle\0") {
            let mut rest = &b[8..];
            take(&mut rest, 8, "bundle time tag")?;
            while !rest.is_empty() {
                let n = be_i32(&mut rest, "bundle element size")?;
                let n = usize::try_from(n)
                    .ok()
                    .filter(|n| n.is_multiple_of(4))
                    .ok_or_else(|| PacketError::Bad(format!("bundle element size {n}")))?;
                let element = take(&mut rest, n, "bundle element")?;
                walk(element, depth + 1, message)?;
            }
            return Ok(());
        }
        let mut rest = b;
        let address = osc_string(&mut rest, "address")?;
        if !address.starts_with('/') {
            return Err(PacketError::Bad(format!("address {address:?}")));
        }
        let tags = osc_string(&mut rest, "type tags")?;
        let Some(tags) = tags.strip_prefix(',') else {
            return Err(PacketError::Bad("type tags without ','".into()));
        };
        let mut args = Vec::with_capacity(tags.len().min(16));
        for tag in tags.chars() {
            args.push(match tag {
                's' => OscArg::Str(osc_string(&mut rest, "string argument")?),
                'f' => OscArg::Float(be_f32(&mut rest, "float argument")?),
                'i' => OscArg::Int(be_i32(&mut rest, "int argument")?),
                // True, false, nil: no payload, nothing to keep.
                'T' | 'F' | 'N' => continue,
                other => return Err(PacketError::Bad(format!("argument type {other:?}"))),
            });
        }
        if !rest.is_empty() {
            return Err(PacketError::Bad("bytes after the arguments".into()));
        }
        message(&address, &args);
        Ok(())
    }
    walk(datagram, 0, message)
}

/// Counts of what a receiver got.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LiveStats {
    /// Datagrams read.
    pub datagrams: u64,
    /// Frames made.
    pub frames: u64,
    /// Datagrams dropped as malformed or oversized.
    pub dropped: u64,
    /// Frames dropped from the record because it was full (see [`MAX_RECORDED`]).
    pub overflowed: u64,
}

/// Most frames kept between two [`LiveReceiver::take_recorded`] calls
/// (10 minutes at 60 fps); older ones are dropped and counted.
pub const MAX_RECORDED: usize = 36_000;

#[derive(Default)]
struct Shared {
    latest: Option<LiveFrame>,
    recorded: std::collections::VecDeque<LiveFrame>,
    stats: LiveStats,
    last_error: Option<String>,
}

/// A thread receiving one source's datagrams on a UDP socket.
pub struct LiveReceiver {
    source: LiveSource,
    local: SocketAddr,
    shared: Arc<Mutex<Shared>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

/// Turns datagrams into frames (the receiver thread's work, apart from the
/// socket, so that tests can drive it).
struct Decoder {
    source: LiveSource,
    /// Per count of shapes a Live Link packet carries (0–52), the list of
    /// their names, made once and shared by every frame of that count (so
    /// that a consumer can tell a list it has mapped already by pointer).
    live_link_names: Vec<Option<Arc<[String]>>>,
    pending: Vec<(String, f32)>,
    pending_names: Option<Arc<[String]>>,
}

impl Decoder {
    fn new(source: LiveSource) -> Decoder {
        Decoder {
            source,
            live_link_names: vec![None; ARKIT_SHAPES.len() + 1],
            pending: Vec::new(),
            pending_names: None,
        }
    }

    /// The frames a datagram completes (Live Link: one; VMC: one per Apply).
    fn decode(&mut self, datagram: &[u8], now: Instant) -> Result<Vec<LiveFrame>, PacketError> {
        match self.source {
            LiveSource::LiveLinkFace => {
                let p = parse_live_link(datagram)?;
                let names = self.live_link_names[p.shapes.len()]
                    .get_or_insert_with(|| {
                        ARKIT_SHAPES[..p.shapes.len()]
                            .iter()
                            .map(|k| k.arkit_name())
                            .collect()
                    })
                    .clone();
                Ok(vec![LiveFrame {
                    names,
                    weights: p.shapes,
                    head_deg: p.head_deg,
                    received: now,
                }])
            }
            LiveSource::Vmc => {
                // Parsed whole before any of it is applied: a bad datagram
                // changes nothing.
                let mut messages: Vec<(String, Vec<OscArg>)> = Vec::new();
                parse_osc(datagram, &mut |address, args| {
                    if address.starts_with("/VMC/Ext/Blend/") {
                        messages.push((address.to_string(), args.to_vec()));
                    }
                })?;
                let mut frames = Vec::new();
                let mut pending = self.pending.clone();
                for (address, args) in messages {
                    match (address.as_str(), args.as_slice()) {
                        ("/VMC/Ext/Blend/Val", [OscArg::Str(name), OscArg::Float(v)]) => {
                            if name.len() > MAX_VMC_NAME || !v.is_finite() {
                                return Err(PacketError::Bad(format!(
                                    "blend value {name:?} = {v}"
                                )));
                            }
                            match pending.iter().position(|(n, _)| n == name) {
                                Some(k) => pending[k].1 = *v,
                                None if pending.len() < MAX_VMC_SHAPES => {
                                    pending.push((name.clone(), *v));
                                }
                                None => {
                                    return Err(PacketError::Bad(format!(
                                        "more than {MAX_VMC_SHAPES} blend names"
                                    )))
                                }
                            }
                        }
                        ("/VMC/Ext/Blend/Apply", []) => {
                            if pending.is_empty() {
                                continue;
                            }
                            // The names list is shared while it stays the same.
                            let same = self.pending_names.as_ref().is_some_and(|names| {
                                names.len() == pending.len()
                                    && names.iter().zip(&pending).all(|(a, (b, _))| a == b)
                            });
                            if !same {
                                self.pending_names =
                                    Some(pending.iter().map(|(n, _)| n.clone()).collect());
                            }
                            let names = self.pending_names.clone().expect("set above");
                            frames.push(LiveFrame {
                                names,
                                weights: pending.iter().map(|(_, v)| *v).collect(),
                                head_deg: None,
                                received: now,
                            });
                        }
                        (address, _) => {
                            return Err(PacketError::Bad(format!(
                                "{address} with arguments {args:?}"
                            )))
                        }
                    }
                }
                self.pending = pending;
                Ok(frames)
            }
        }
    }
}

impl LiveReceiver {
    /// Binds `address` (UDP) and receives `source`'s datagrams on a thread
    /// until dropped. Listen on `127.0.0.1` unless another machine sends.
    pub fn start(source: LiveSource, address: SocketAddr) -> std::io::Result<LiveReceiver> {
        let socket = UdpSocket::bind(address)?;
        socket.set_read_timeout(Some(Duration::from_millis(50)))?;
        let local = socket.local_addr()?;
        let shared = Arc::new(Mutex::new(Shared::default()));
        let stop = Arc::new(AtomicBool::new(false));
        let thread = {
            let (shared, stop) = (shared.clone(), stop.clone());
            std::thread::Builder::new()
                .name(format!("movemap live {}", source.label()))
                .spawn(move || receive(socket, source, &shared, &stop))?
        };
        Ok(LiveReceiver {
            source,
            local,
            shared,
            stop,
            thread: Some(thread),
        })
    }

    /// The source.
    pub fn source(&self) -> LiveSource {
        self.source
    }

    /// The address the socket is bound to.
    pub fn local_addr(&self) -> SocketAddr {
        self.local
    }

    /// The newest frame, if any came.
    pub fn latest(&self) -> Option<LiveFrame> {
        self.lock().latest.clone()
    }

    /// The frames that came since the last call, oldest first (at most
    /// [`MAX_RECORDED`]).
    pub fn take_recorded(&self) -> Vec<LiveFrame> {
        self.lock().recorded.drain(..).collect()
    }

    /// What the receiver got so far, and the newest reason a datagram was dropped.
    pub fn stats(&self) -> (LiveStats, Option<String>) {
        let shared = self.lock();
        (shared.stats, shared.last_error.clone())
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Shared> {
        // A panic on the receiver thread cannot leave the counts half-made.
        self.shared.lock().unwrap_or_else(|e| e.into_inner())
    }
}

impl Drop for LiveReceiver {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

fn receive(socket: UdpSocket, source: LiveSource, shared: &Mutex<Shared>, stop: &AtomicBool) {
    let mut buffer = vec![0u8; MAX_DATAGRAM + 1];
    let mut decoder = Decoder::new(source);
    while !stop.load(Ordering::Relaxed) {
        let n = match socket.recv_from(&mut buffer) {
            Ok((n, _)) => n,
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                continue
            }
            Err(e) => {
                let mut s = shared.lock().unwrap_or_else(|e| e.into_inner());
                s.last_error = Some(e.to_string());
                std::thread::sleep(Duration::from_millis(50));
                continue;
            }
        };
        let now = Instant::now();
        let result = if n > MAX_DATAGRAM {
            Err(PacketError::Bad(format!(
                "datagram over {MAX_DATAGRAM} bytes"
            )))
        } else {
            decoder.decode(&buffer[..n], now)
        };
        let mut s = shared.lock().unwrap_or_else(|e| e.into_inner());
        s.stats.datagrams += 1;
        match result {
            Ok(frames) => {
                for frame in frames {
                    s.stats.frames += 1;
                    if s.recorded.len() >= MAX_RECORDED {
                        s.recorded.pop_front();
                        s.stats.overflowed += 1;
                    }
                    s.recorded.push_back(frame.clone());
                    s.latest = Some(frame);
                }
            }
            Err(e) => {
                s.stats.dropped += 1;
                s.last_error = Some(e.to_string());
            }
        }
    }
}

/// A Live Link Face datagram of `values` (at most 61), for tests and tools
/// that send one.
pub fn live_link_datagram(subject: &str, frame: i32, values: &[f32]) -> Vec<u8> {
    let mut out = vec![6u8];
    let device = "00000000-0000-0000-0000-000000000000";
    for s in [device, subject] {
        out.extend((s.len() as i32).to_be_bytes());
        out.extend(s.as_bytes());
    }
    out.extend(frame.to_be_bytes());
    out.extend(0.0f32.to_be_bytes());
    out.extend(60i32.to_be_bytes());
    out.extend(1i32.to_be_bytes());
    out.push(values.len().min(255) as u8);
    for v in values {
        out.extend(v.to_be_bytes());
    }
    out
}

/// An OSC message with string and float arguments, for tests and tools.
pub fn osc_message(address: &str, args: &[OscArg]) -> Vec<u8> {
    fn string(out: &mut Vec<u8>, s: &str) {
        out.extend(s.as_bytes());
        out.push(0);
        while !out.len().is_multiple_of(4) {
            out.push(0);
        }
    }
    let mut out = Vec::new();
    string(&mut out, address);
    let tags: String = std::iter::once(',')
        .chain(args.iter().map(|a| match a {
            OscArg::Str(_) => 's',
            OscArg::Float(_) => 'f',
            OscArg::Int(_) => 'i',
        }))
        .collect();
    string(&mut out, &tags);
    for a in args {
        match a {
            OscArg::Str(s) => string(&mut out, s),
            OscArg::Float(f) => out.extend(f.to_be_bytes()),
            OscArg::Int(i) => out.extend(i.to_be_bytes()),
        }
    }
    out
}

/// An OSC bundle of `messages`.
pub fn osc_bundle(messages: &[Vec<u8>]) -> Vec<u8> {
    let mut out = b"#bundle\0".to_vec();
    out.extend(1u64.to_be_bytes());
    for m in messages {
        out.extend((m.len() as i32).to_be_bytes());
        out.extend(m);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn values() -> Vec<f32> {
        (0..61).map(|k| k as f32 / 100.0).collect()
    }

    #[test]
    fn live_link_packets_round_trip_and_bad_ones_are_refused() {
        let d = live_link_datagram("iPhone", 42, &values());
        let p = parse_live_link(&d).expect("parse");
        assert_eq!((p.subject.as_str(), p.frame), ("iPhone", 42));
        assert_eq!(p.shapes.len(), 52);
        assert_eq!(p.shapes[17], 0.17); // JawOpen
        assert_eq!(p.head_deg, Some([0.52 * 180.0, 0.53 * 180.0, 0.54 * 180.0]));
        // Every truncation, a byte too many, a wrong version, a huge name, NaN.
        for n in 0..d.len() {
            assert!(parse_live_link(&d[..n]).is_err(), "{n} bytes");
        }
        let mut longer = d.clone();
        longer.push(0);
        assert!(parse_live_link(&longer).is_err());
        let mut version = d.clone();
        version[0] = 5;
        assert!(parse_live_link(&version).is_err());
        let mut huge = d.clone();
        huge[1..5].copy_from_slice(&i32::MAX.to_be_bytes());
        assert!(matches!(parse_live_link(&huge), Err(PacketError::Bad(_))));
        let mut nan = values();
        nan[3] = f32::NAN;
        assert!(parse_live_link(&live_link_datagram("x", 0, &nan)).is_err());
        assert!(parse_live_link(&live_link_datagram("x", 0, &[0.0; 62])).is_err());
    }

    #[test]
    fn vmc_frames_are_made_at_apply() {
        let val = |n: &str, v: f32| {
            osc_message(
                "/VMC/Ext/Blend/Val",
                &[OscArg::Str(n.into()), OscArg::Float(v)],
            )
        };
        let apply = osc_message("/VMC/Ext/Blend/Apply", &[]);
        let bone = osc_message(
            "/VMC/Ext/Bone/Pos",
            &[OscArg::Str("Head".into()), OscArg::Float(0.0)],
        );
        let mut d = Decoder::new(LiveSource::Vmc);
        let now = Instant::now();
        assert!(d
            .decode(&val("EyeBlinkLeft", 0.25), now)
            .expect("val")
            .is_empty());
        let frames = d
            .decode(
                &osc_bundle(&[val("JawOpen", 0.5), bone, apply.clone()]),
                now,
            )
            .expect("bundle");
        assert_eq!(frames.len(), 1);
        assert_eq!(&*frames[0].names, ["EyeBlinkLeft", "JawOpen"]);
        assert_eq!(frames[0].weights, [0.25, 0.5]);
        // A bad datagram changes nothing, and the stream goes on.
        let mut bad = osc_bundle(&[val("JawOpen", 0.9), apply.clone()]);
        bad.truncate(bad.len() - 2);
        assert!(d.decode(&bad, now).is_err());
        let frames = d.decode(&apply, now).expect("apply");
        assert_eq!(frames[0].weights, [0.25, 0.5]);
        for garbage in [&b""[..], b"/x\0\0", b"#bundle\0", b"abc\0,f\0\0\0\0\0\0"] {
            assert!(d.decode(garbage, now).is_err(), "{garbage:?}");
        }
        let nan = val("JawOpen", f32::NAN);
        assert!(d.decode(&nan, now).is_err());
    }

    #[test]
    fn a_good_stream_keeps_every_frame_beside_a_flood_of_bad_datagrams() {
        let receiver = LiveReceiver::start(
            LiveSource::LiveLinkFace,
            "127.0.0.1:0".parse().expect("address"),
        )
        .expect("bind");
        let to = receiver.local_addr();
        let good = UdpSocket::bind("127.0.0.1:0").expect("good sender");
        let bad = UdpSocket::bind("127.0.0.1:0").expect("bad sender");
        let mut v = values();
        let frames = 100;
        for f in 0..frames {
            v[17] = f as f32 / frames as f32;
            good.send_to(&live_link_datagram("good", f, &v), to)
                .expect("send");
            for k in 0..10u8 {
                // Truncated, oversized, random.
                let junk: Vec<u8> = match k % 3 {
                    0 => live_link_datagram("bad", f, &v)[..100].to_vec(),
                    1 => vec![6u8; 2000],
                    _ => (0..64).map(|i| (i as u8).wrapping_mul(k)).collect(),
                };
                bad.send_to(&junk, to).expect("send junk");
            }
            // 10,000 bad datagrams a second; paced so the socket's buffer
            // (the kernel's, not the receiver) never overflows.
            std::thread::sleep(Duration::from_millis(1));
        }
        let deadline = Instant::now() + Duration::from_secs(5);
        while receiver.stats().0.datagrams < frames as u64 * 11 && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(10));
        }
        let (stats, why) = receiver.stats();
        assert_eq!(stats.frames, frames as u64, "{stats:?}");
        assert_eq!(stats.dropped, frames as u64 * 10, "{stats:?}");
        assert!(why.is_some());
        let recorded = receiver.take_recorded();
        assert_eq!(recorded.len(), frames as usize);
        for (f, frame) in recorded.iter().enumerate() {
            assert_eq!(frame.weights[17], f as f32 / frames as f32);
            assert_eq!(frame.names[17], "jawOpen");
        }
        assert_eq!(receiver.latest().map(|f| f.weights[17]), Some(0.99));
        // One list of names for the whole stream.
        assert!(recorded
            .windows(2)
            .all(|w| Arc::ptr_eq(&w[0].names, &w[1].names)));
    }
}
