//! One CAN frame as it travels on the bus, and one line of a log: the frame with its time, its
//! interface and its direction.
//!
//! The frame stores its payload inline (64 bytes, the CAN FD maximum) so that frames can be
//! copied, queued and decoded without touching the heap. Fields are private: the constructors
//! check the invariants (identifier width, payload length, flags) once, and everything after
//! that can rely on them without re-checking or panicking.

use thiserror::Error;

/// Largest payload of a classic CAN frame, in bytes.
pub const CAN_MAX_LEN: usize = 8;
/// Largest payload of a CAN FD frame, in bytes.
pub const CANFD_MAX_LEN: usize = 64;
/// Largest 11-bit (standard) identifier.
pub const CAN_SFF_MASK: u32 = 0x7FF;
/// Largest 29-bit (extended) identifier.
pub const CAN_EFF_MASK: u32 = 0x1FFF_FFFF;
/// SocketCAN's error-frame flag in the 32-bit `can_id` (linux/can.h); candump prints it as part
/// of an 8-digit identifier, e.g. `20000080#...`.
pub const CAN_ERR_FLAG: u32 = 0x2000_0000;
/// CAN FD flag bit: bit rate switch (the data phase ran at the higher rate).
pub const CANFD_BRS: u8 = 0x01;
/// CAN FD flag bit: error state indicator (the sender was error passive).
pub const CANFD_ESI: u8 = 0x02;
/// CAN FD flag bit: newer kernels mark every FD frame with it (`CANFD_FDF`).
pub const CANFD_FDF: u8 = 0x04;

/// Payload lengths a CAN FD frame can have on the wire (DLC 0..15).
const FD_LENGTHS: [u8; 16] = [0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64];

const KIND_EXTENDED: u8 = 0x01;
const KIND_FD: u8 = 0x02;
const KIND_REMOTE: u8 = 0x04;
const KIND_ERROR: u8 = 0x08;

/// Why a [`CanFrame`] could not be built: the identifier or payload does not fit the kind of
/// frame asked for.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum FrameError {
    /// A standard identifier has 11 bits, an extended one 29.
    #[error("identifier 0x{id:X} does not fit in {bits} bits")]
    IdTooLarge {
        /// The identifier that was given.
        id: u32,
        /// 11 for standard, 29 for extended identifiers.
        bits: u8,
    },
    /// More payload than the frame kind carries (8 classic, 64 FD).
    #[error("{len} data bytes, at most {max} allowed in a {kind} frame")]
    TooLong {
        /// Bytes given.
        len: usize,
        /// Bytes allowed.
        max: usize,
        /// "classic", "CAN FD", "remote" or "error".
        kind: &'static str,
    },
    /// The FD flags are one nibble (BRS, ESI, FDF and a reserved bit).
    #[error("CAN FD flags 0x{0:X} do not fit in one hex digit")]
    BadFdFlags(u8),
    /// The raw DLC of a classic 8-byte frame can only be 9..=15 (values above 8 that still
    /// mean 8 bytes).
    #[error("raw DLC {dlc} is not allowed (only 9..=15 on a classic frame with 8 data bytes)")]
    BadRawDlc {
        /// The raw DLC given.
        dlc: u8,
    },
}

/// A CAN frame: identifier, payload and the kind of frame (classic, FD, remote, error).
///
/// It is `Copy` and 72 bytes large; the payload lives inline. For an error frame, [`id`]
/// returns the error class bits (the `can_id` without [`CAN_ERR_FLAG`]).
///
/// [`id`]: CanFrame::id
#[derive(Clone, Copy)]
pub struct CanFrame {
    id: u32,
    kind: u8,
    fd_flags: u8,
    len: u8,
    /// Raw DLC 9..=15 of a classic frame with 8 bytes, or 0 when the DLC equals the length.
    len8_dlc: u8,
    data: [u8; CANFD_MAX_LEN],
}

impl CanFrame {
    /// A classic data frame (up to 8 bytes).
    pub fn new_classic(id: u32, extended: bool, data: &[u8]) -> Result<Self, FrameError> {
        check_id(id, extended)?;
        check_len(data.len(), CAN_MAX_LEN, "classic")?;
        Ok(Self::build(id, extended_kind(extended), 0, data))
    }

    /// A CAN FD data frame (up to 64 bytes); `fd_flags` is the raw flags nibble
    /// ([`CANFD_BRS`], [`CANFD_ESI`], [`CANFD_FDF`]).
    pub fn new_fd(id: u32, extended: bool, data: &[u8], fd_flags: u8) -> Result<Self, FrameError> {
        check_id(id, extended)?;
        check_len(data.len(), CANFD_MAX_LEN, "CAN FD")?;
        if fd_flags > 0x0F {
            return Err(FrameError::BadFdFlags(fd_flags));
        }
        let mut frame = Self::build(id, extended_kind(extended) | KIND_FD, 0, data);
        frame.fd_flags = fd_flags;
        Ok(frame)
    }

    /// A remote (RTR) frame asking for `len` bytes (0..=8); it carries no data.
    pub fn new_remote(id: u32, extended: bool, len: u8) -> Result<Self, FrameError> {
        check_id(id, extended)?;
        check_len(usize::from(len), CAN_MAX_LEN, "remote")?;
        let mut frame = Self::build(id, extended_kind(extended) | KIND_REMOTE, 0, &[]);
        frame.len = len;
        Ok(frame)
    }

    /// An error frame as SocketCAN reports it: `class` is the `can_id` without
    /// [`CAN_ERR_FLAG`] (CAN_ERR_* class bits), `data` the error details (usually 8 bytes).
    pub fn new_error(class: u32, data: &[u8]) -> Result<Self, FrameError> {
        if class > CAN_EFF_MASK {
            return Err(FrameError::IdTooLarge {
                id: class,
                bits: 29,
            });
        }
        check_len(data.len(), CAN_MAX_LEN, "error")?;
        Ok(Self::build(class, KIND_ERROR, 0, data))
    }

    /// Sets the raw DLC (9..=15) of a classic frame with 8 data bytes, as Linux allows with
    /// `CAN_CTRLMODE_CC_LEN8_DLC`; 0 clears it.
    pub fn with_raw_dlc(mut self, dlc: u8) -> Result<Self, FrameError> {
        let classic8 = self.kind & (KIND_FD | KIND_ERROR) == 0 && self.len == 8;
        if dlc == 0 || (classic8 && (9..=15).contains(&dlc)) {
            self.len8_dlc = dlc;
            Ok(self)
        } else {
            Err(FrameError::BadRawDlc { dlc })
        }
    }

    /// The empty classic frame with id 0: a place for a reader to write frames into.
    pub(crate) const fn empty() -> Self {
        Self {
            id: 0,
            kind: 0,
            fd_flags: 0,
            len: 0,
            len8_dlc: 0,
            data: [0; CANFD_MAX_LEN],
        }
    }

    /// Makes this frame, in place, what [`CanFrame::new_classic`] makes of `id`, `extended` and
    /// `data[..len]` (the bytes past `len` zero), for a caller that checked both already: the
    /// candump fast reader, which writes each line's frame into the same record instead of
    /// building one and moving it. Out-of-range arguments are cut to fit (not reached).
    #[inline]
    pub(crate) fn set_classic(&mut self, id: u32, extended: bool, data: [u8; 8], len: u8) {
        let len = len.min(CAN_MAX_LEN as u8);
        self.id = id & if extended { CAN_EFF_MASK } else { CAN_SFF_MASK };
        self.kind = extended_kind(extended);
        self.fd_flags = 0;
        self.len = len;
        self.len8_dlc = 0;
        let mut bytes = data;
        bytes[usize::from(len)..].fill(0);
        self.data = [0; CANFD_MAX_LEN];
        self.data[..CAN_MAX_LEN].copy_from_slice(&bytes);
    }

    fn build(id: u32, kind: u8, fd_flags: u8, data: &[u8]) -> Self {
        let mut buf = [0u8; CANFD_MAX_LEN];
        let n = data.len().min(CANFD_MAX_LEN);
        buf[..n].copy_from_slice(&data[..n]);
        Self {
            id,
            kind,
            fd_flags,
            len: n as u8,
            len8_dlc: 0,
            data: buf,
        }
    }

    /// The identifier: 11 or 29 bits, or the error class of an error frame.
    #[inline]
    pub fn id(&self) -> u32 {
        self.id
    }

    /// True for a 29-bit identifier.
    #[inline]
    pub fn is_extended(&self) -> bool {
        self.kind & KIND_EXTENDED != 0
    }

    /// True for a CAN FD frame.
    #[inline]
    pub fn is_fd(&self) -> bool {
        self.kind & KIND_FD != 0
    }

    /// True for a remote (RTR) frame.
    #[inline]
    pub fn is_remote(&self) -> bool {
        self.kind & KIND_REMOTE != 0
    }

    /// True for an error frame (SocketCAN `CAN_ERR_FLAG`).
    #[inline]
    pub fn is_error(&self) -> bool {
        self.kind & KIND_ERROR != 0
    }

    /// The raw CAN FD flags nibble (0 for other frames).
    #[inline]
    pub fn fd_flags(&self) -> u8 {
        self.fd_flags
    }

    /// CAN FD bit rate switch.
    #[inline]
    pub fn brs(&self) -> bool {
        self.fd_flags & CANFD_BRS != 0
    }

    /// CAN FD error state indicator.
    #[inline]
    pub fn esi(&self) -> bool {
        self.fd_flags & CANFD_ESI != 0
    }

    /// Payload length in bytes; for a remote frame the requested length.
    #[inline]
    pub fn len(&self) -> usize {
        usize::from(self.len)
    }

    /// True when the frame has no payload bytes.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Raw DLC 9..=15 of a classic 8-byte frame, or 0 when none was given.
    #[inline]
    pub fn raw_dlc(&self) -> u8 {
        self.len8_dlc
    }

    /// The payload (empty for a remote frame).
    #[inline]
    pub fn data(&self) -> &[u8] {
        if self.is_remote() {
            &[]
        } else {
            &self.data[..usize::from(self.len)]
        }
    }

    /// The 32-bit `can_id` SocketCAN would use: identifier plus EFF/RTR/ERR flag bits.
    pub fn socketcan_id(&self) -> u32 {
        let mut id = self.id;
        if self.is_extended() {
            id |= 0x8000_0000;
        }
        if self.is_remote() {
            id |= 0x4000_0000;
        }
        if self.is_error() {
            id |= CAN_ERR_FLAG;
        }
        id
    }

    /// True when `len` is a payload length an FD frame can have on the wire (0..=8, 12, 16,
    /// 20, 24, 32, 48, 64); candump logs may hold other lengths, which this type keeps.
    pub fn is_wire_fd_len(len: usize) -> bool {
        FD_LENGTHS.iter().any(|&l| usize::from(l) == len)
    }
}

impl PartialEq for CanFrame {
    fn eq(&self, other: &Self) -> bool {
        self.id == other.id
            && self.kind == other.kind
            && self.fd_flags == other.fd_flags
            && self.len == other.len
            && self.len8_dlc == other.len8_dlc
            && self.data() == other.data()
    }
}

impl Eq for CanFrame {}

impl std::fmt::Debug for CanFrame {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CanFrame")
            .field("id", &format_args!("0x{:X}", self.id))
            .field("extended", &self.is_extended())
            .field("fd", &self.is_fd())
            .field("fd_flags", &self.fd_flags)
            .field("remote", &self.is_remote())
            .field("error", &self.is_error())
            .field("len", &self.len)
            .field("raw_dlc", &self.len8_dlc)
            .field("data", &self.data())
            .finish()
    }
}

fn extended_kind(extended: bool) -> u8 {
    if extended {
        KIND_EXTENDED
    } else {
        0
    }
}

fn check_id(id: u32, extended: bool) -> Result<(), FrameError> {
    let (mask, bits) = if extended {
        (CAN_EFF_MASK, 29)
    } else {
        (CAN_SFF_MASK, 11)
    };
    if id > mask {
        Err(FrameError::IdTooLarge { id, bits })
    } else {
        Ok(())
    }
}

fn check_len(len: usize, max: usize, kind: &'static str) -> Result<(), FrameError> {
    if len > max {
        Err(FrameError::TooLong { len, max, kind })
    } else {
        Ok(())
    }
}

/// Which way a logged frame went, as newer candump prints it after the frame (` R` / ` T`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Direction {
    /// Received from the bus.
    Rx,
    /// Sent by this host.
    Tx,
}

/// A small handle for an interface name (`can0`, `vcan1`), so that records stay `Copy` and
/// parsing a line allocates nothing; the reader that produced a record resolves it back to the
/// name ([`CandumpReader::interface_name`](super::candump::CandumpReader::interface_name)).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct InterfaceId(pub u16);

/// One line of a candump log: when, on which interface, which frame, and (if the log says)
/// which way it went.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LogRecord {
    /// Time stamp in microseconds (since the Unix epoch for live logs, since an arbitrary
    /// start for synthetic ones). Digits finer than a microsecond are dropped when read.
    pub timestamp_us: u64,
    /// The interface the frame was seen on.
    pub interface: InterfaceId,
    /// The frame.
    pub frame: CanFrame,
    /// Direction flag if the log carries one.
    pub direction: Option<Direction>,
}

impl LogRecord {
    /// The time stamp in seconds, for the model clock.
    pub fn timestamp_s(&self) -> f64 {
        (self.timestamp_us / 1_000_000) as f64 + (self.timestamp_us % 1_000_000) as f64 * 1e-6
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn classic_frame_checks_id_and_length() {
        let f = CanFrame::new_classic(0x123, false, &[1, 2, 3]).unwrap();
        assert_eq!(f.id(), 0x123);
        assert_eq!(f.data(), &[1, 2, 3]);
        assert!(!f.is_extended() && !f.is_fd() && !f.is_remote() && !f.is_error());
        assert!(matches!(
            CanFrame::new_classic(0x800, false, &[]),
            Err(FrameError::IdTooLarge { bits: 11, .. })
        ));
        assert!(CanFrame::new_classic(0x1FFF_FFFF, true, &[]).is_ok());
        assert!(CanFrame::new_classic(0x2000_0000, true, &[]).is_err());
        assert!(matches!(
            CanFrame::new_classic(1, false, &[0; 9]),
            Err(FrameError::TooLong { len: 9, max: 8, .. })
        ));
    }

    #[test]
    fn fd_frame_holds_64_bytes_and_flags() {
        let data: Vec<u8> = (0..64).collect();
        let f = CanFrame::new_fd(0x1ABCDEF, true, &data, CANFD_BRS | CANFD_ESI).unwrap();
        assert_eq!(f.len(), 64);
        assert_eq!(f.data()[63], 63);
        assert!(f.is_fd() && f.brs() && f.esi() && f.is_extended());
        assert!(CanFrame::new_fd(1, false, &[0; 65], 0).is_err());
        assert!(CanFrame::new_fd(1, false, &[], 0x10).is_err());
        assert!(CanFrame::is_wire_fd_len(48) && !CanFrame::is_wire_fd_len(9));
    }

    #[test]
    fn remote_and_error_frames() {
        let r = CanFrame::new_remote(0x7FF, false, 5).unwrap();
        assert!(r.is_remote());
        assert_eq!(r.len(), 5);
        assert!(r.data().is_empty());
        assert_eq!(r.socketcan_id(), 0x4000_07FF);
        let e = CanFrame::new_error(0x80, &[0; 8]).unwrap();
        assert!(e.is_error());
        assert_eq!(e.socketcan_id(), 0x2000_0080);
    }

    #[test]
    fn raw_dlc_only_on_classic_eight_byte_frames() {
        let f = CanFrame::new_classic(1, false, &[0; 8]).unwrap();
        assert_eq!(f.with_raw_dlc(0xC).unwrap().raw_dlc(), 0xC);
        assert!(f.with_raw_dlc(8).is_err());
        let short = CanFrame::new_classic(1, false, &[0; 7]).unwrap();
        assert!(short.with_raw_dlc(9).is_err());
    }

    #[test]
    fn a_frame_set_in_place_is_the_built_one_whatever_was_there() {
        let before = [
            CanFrame::new_fd(0x1FF, true, &[0xAB; 64], 5).unwrap(),
            CanFrame::new_fd(0x12, false, &[0xCD; 12], 1).unwrap(),
            CanFrame::new_remote(0x7FF, false, 8).unwrap(),
            CanFrame::new_classic(0x1, false, &[0xEE; 8])
                .unwrap()
                .with_raw_dlc(12)
                .unwrap(),
            CanFrame::new_error(0x80, &[0x11; 8]).unwrap(),
            CanFrame::empty(),
        ];
        for old in before {
            for len in 0..=8u8 {
                for (id, ext) in [(0x123, false), (0x18FF_11A0, true)] {
                    let bytes = [1, 2, 3, 4, 5, 6, 7, 8];
                    let mut f = old;
                    f.set_classic(id, ext, bytes, len);
                    let built = CanFrame::new_classic(id, ext, &bytes[..usize::from(len)]).unwrap();
                    assert_eq!(f, built);
                    assert_eq!(f.data, built.data, "every byte of the payload");
                    assert_eq!(
                        (f.kind, f.fd_flags, f.len8_dlc),
                        (built.kind, built.fd_flags, built.len8_dlc)
                    );
                }
            }
        }
    }

    #[test]
    fn equality_ignores_bytes_past_the_length() {
        let a = CanFrame::new_classic(1, false, &[1, 2]).unwrap();
        let b = CanFrame::new_classic(1, false, &[1, 2]).unwrap();
        assert_eq!(a, b);
        assert_ne!(a, CanFrame::new_classic(1, true, &[1, 2]).unwrap());
    }

    #[test]
    fn timestamp_in_seconds() {
        let r = LogRecord {
            timestamp_us: 1_436_509_052_249_713,
            interface: InterfaceId(0),
            frame: CanFrame::new_classic(1, false, &[]).unwrap(),
            direction: None,
        };
        assert!((r.timestamp_s() - 1_436_509_052.249_713).abs() < 1e-6);
    }
}
