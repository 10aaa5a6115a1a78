//! A DBC database turned into a decoding table: built once from a DBC file (parsed with the
//! `can-dbc` crate), then every frame is a table lookup plus a few shifts per signal.
//!
//! Decoding writes into a caller's callback or slice and allocates nothing. What the decoder
//! does with frames that do not match the DBC (the choices differ from cantools, which raises
//! and decodes nothing when the frame length is not the DBC's):
//!
//! * unknown identifier: [`DecodeError::UnknownId`], nothing decoded;
//! * remote and error frames: [`DecodeError::NotDataFrame`], nothing decoded;
//! * frame shorter than the DBC length: the signals that lie wholly inside the payload are
//!   decoded, the rest skipped, and [`FrameProblem::Short`] reported;
//! * frame longer than the DBC length: all signals decoded, [`FrameProblem::Long`] reported;
//! * multiplexor value that selects no signals the DBC knows: the plain signals and the
//!   multiplexor are decoded, [`FrameProblem::UnknownMuxValue`] reported.
//!
//! Multiplexing follows the DBC: a plain `M` switch with `m<k>` signals, or extended
//! multiplexing (`SG_MUL_VAL_`, nested switches, value ranges). Switch values are compared raw
//! (cantools compares the scaled value; the two differ only for a switch with a factor or
//! offset, which no sane DBC has).

use std::collections::HashMap;
use std::path::Path;

use can_dbc::{
    AttributeValue, ByteOrder as DbcByteOrder, Comment, MessageId, MultiplexIndicator,
    NumericValue, SignalExtendedValueType, ValueDescription, ValueType as DbcValueType,
};
use thiserror::Error;

use super::frame::{CanFrame, CANFD_MAX_LEN, CAN_SFF_MASK};
use super::signal::{ByteOrder, MuxCondition, SignalDef, SignalValue, ValueType};

/// Most multiplexor switches one message may have (nested multiplexing included).
pub const MAX_MULTIPLEXORS: usize = 32;

/// Why a DBC file could not be turned into a decoder; names the file and, where it applies,
/// the message and signal.
#[derive(Debug, Error)]
pub enum DbcLoadError {
    /// The file could not be read.
    #[error("{path}: cannot read DBC file: {source}")]
    Read {
        /// File name.
        path: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The bytes are neither UTF-8 nor Windows-1252.
    #[error("{path}: DBC file is neither UTF-8 nor Windows-1252 text")]
    Encoding {
        /// File name.
        path: String,
    },
    /// The DBC parser rejected the text.
    #[error("{path}: DBC syntax error: {message}")]
    Parse {
        /// File name.
        path: String,
        /// The parser's message (with line and column where it gives them).
        message: String,
    },
    /// A message definition is unusable.
    #[error("{path}: message {message} (id 0x{id:X}): {what}")]
    Message {
        /// File name.
        path: String,
        /// Message name.
        message: String,
        /// Identifier as in the file (without the extended bit).
        id: u32,
        /// What is wrong.
        what: String,
    },
    /// A signal definition is unusable.
    #[error("{path}: message {message}, signal {signal}: {what}")]
    Signal {
        /// File name.
        path: String,
        /// Message name.
        message: String,
        /// Signal name.
        signal: String,
        /// What is wrong.
        what: String,
    },
}

/// Why a frame could not be decoded at all, or what was wrong with one that was partly
/// decoded; names the frame identifier and, where known, the message.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum DecodeError {
    /// No message in the DBC has this identifier.
    #[error("frame 0x{id:X} ({}): identifier not in the DBC", ext_name(*.extended))]
    UnknownId {
        /// Identifier.
        id: u32,
        /// 29-bit identifier?
        extended: bool,
    },
    /// Remote and error frames carry no signals.
    #[error("frame 0x{id:X}: {kind} frame carries no signals")]
    NotDataFrame {
        /// Identifier (error class for error frames).
        id: u32,
        /// "remote" or "error".
        kind: &'static str,
    },
    /// The payload is shorter than the DBC length; only the signals inside it were decoded.
    #[error("frame 0x{id:X} ({message}): {got} data bytes, the DBC says {expected}; signals past byte {got} not decoded")]
    ShortFrame {
        /// Identifier.
        id: u32,
        /// Message name.
        message: String,
        /// Payload bytes.
        got: usize,
        /// DBC length.
        expected: usize,
    },
    /// The payload is longer than the DBC length; the extra bytes were ignored.
    #[error("frame 0x{id:X} ({message}): {got} data bytes, the DBC says {expected}")]
    LongFrame {
        /// Identifier.
        id: u32,
        /// Message name.
        message: String,
        /// Payload bytes.
        got: usize,
        /// DBC length.
        expected: usize,
    },
    /// A multiplexor holds a value that selects none of the DBC's multiplexed signals.
    #[error("frame 0x{id:X} ({message}): multiplexor {signal} = {value} selects no signal")]
    UnknownMuxValue {
        /// Identifier.
        id: u32,
        /// Message name.
        message: String,
        /// Multiplexor signal name.
        signal: String,
        /// Its raw value.
        value: u64,
    },
}

fn ext_name(extended: bool) -> &'static str {
    if extended {
        "extended"
    } else {
        "standard"
    }
}

/// What was wrong with a frame that was still (partly) decoded. Cheap to return; turn it into
/// a [`DecodeError`] with [`Decoded::error`] for a message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameProblem {
    /// Fewer payload bytes than the DBC length.
    Short {
        /// Payload bytes.
        got: usize,
        /// DBC length.
        expected: usize,
    },
    /// More payload bytes than the DBC length.
    Long {
        /// Payload bytes.
        got: usize,
        /// DBC length.
        expected: usize,
    },
    /// A multiplexor value that selects no signal.
    UnknownMuxValue {
        /// Index of the multiplexor signal in the message.
        switch: usize,
        /// Its raw value.
        value: u64,
    },
}

/// The result of decoding one frame: which message, how many signals went to the sink, and
/// what (if anything) was wrong with the frame.
#[derive(Debug, Clone, Copy)]
pub struct Decoded<'d> {
    /// The message the frame matched.
    pub message: &'d MessageDef,
    /// Number of signals passed to the sink.
    pub signals: usize,
    /// A problem with the frame, if any.
    pub problem: Option<FrameProblem>,
}

impl Decoded<'_> {
    /// The problem as an error naming the frame and message (allocates; for reporting).
    pub fn error(&self) -> Option<DecodeError> {
        let m = self.message;
        self.problem.map(|p| match p {
            FrameProblem::Short { got, expected } => DecodeError::ShortFrame {
                id: m.id,
                message: m.name.clone(),
                got,
                expected,
            },
            FrameProblem::Long { got, expected } => DecodeError::LongFrame {
                id: m.id,
                message: m.name.clone(),
                got,
                expected,
            },
            FrameProblem::UnknownMuxValue { switch, value } => DecodeError::UnknownMuxValue {
                id: m.id,
                message: m.name.clone(),
                signal: m
                    .signals
                    .get(switch)
                    .map_or_else(|| format!("#{switch}"), |s| s.name.clone()),
                value,
            },
        })
    }
}

/// A multiplexor switch of a message and the values its multiplexed signals are defined for.
#[derive(Debug, Clone, PartialEq)]
struct MuxInfo {
    signal: usize,
    /// Sorted, merged inclusive ranges of defined switch values (empty: no multiplexed
    /// signals, so any value is fine).
    known: Vec<(u64, u64)>,
}

/// A message of the DBC with its signals and the order to decode them in.
#[derive(Debug, Clone, PartialEq)]
pub struct MessageDef {
    /// Identifier (11 or 29 bits, without the DBC's bit 31).
    pub id: u32,
    /// True for a 29-bit identifier (bit 31 set in the DBC).
    pub extended: bool,
    /// Message name.
    pub name: String,
    /// Payload length from the DBC, in bytes (up to 64 for CAN FD).
    pub size_bytes: usize,
    /// Sending node, if named.
    pub transmitter: Option<String>,
    /// `GenMsgCycleTime` attribute in milliseconds, if given (and not 0).
    pub cycle_time_ms: Option<u32>,
    /// `CM_ BO_` comment, if any.
    pub comment: Option<String>,
    /// Signals in DBC file order; indices into this list identify signals everywhere.
    pub signals: Vec<SignalDef>,
    /// Signal comments (`CM_ SG_`), by signal index.
    pub signal_comments: Vec<Option<String>>,
    decode_order: Vec<u16>,
    display_order: Vec<u16>,
    multiplexors: Vec<MuxInfo>,
}

impl MessageDef {
    /// Index of the signal with this name.
    pub fn signal_index(&self, name: &str) -> Option<usize> {
        self.signals.iter().position(|s| s.name == name)
    }

    /// The signal with this name.
    pub fn signal(&self, name: &str) -> Option<&SignalDef> {
        self.signals.iter().find(|s| s.name == name)
    }

    /// Signal indices in the order cantools prints them (by start bit: LSB for Intel, MSB in
    /// network order for Motorola; ties in file order).
    pub fn display_order(&self) -> &[u16] {
        &self.display_order
    }

    /// True if the frame should go out as CAN FD (DBC length above 8 bytes).
    pub fn is_fd(&self) -> bool {
        self.size_bytes > 8
    }

    /// For a multiplexor signal: the sorted switch values its multiplexed signals are defined
    /// for (as cantools lists them in its "expected multiplexer id" error). Ranges longer than
    /// 1024 values are cut short.
    pub fn multiplexor_values(&self, switch: usize) -> Vec<u64> {
        let mut out = Vec::new();
        if let Some(m) = self.multiplexors.iter().find(|m| m.signal == switch) {
            for &(lo, hi) in &m.known {
                let mut v = lo;
                while v <= hi && out.len() < 1024 {
                    out.push(v);
                    if v == u64::MAX {
                        break;
                    }
                    v += 1;
                }
            }
        }
        out
    }

    /// Decodes a payload, passing `(signal index, signal, value)` for every signal present to
    /// `sink`; multiplexors come before the signals they select. Allocates nothing.
    #[inline]
    pub fn decode<'d, F>(&'d self, data: &[u8], mut sink: F) -> Decoded<'d>
    where
        F: FnMut(usize, &'d SignalDef, SignalValue),
    {
        let mut problem = match data.len().cmp(&self.size_bytes) {
            std::cmp::Ordering::Less => Some(FrameProblem::Short {
                got: data.len(),
                expected: self.size_bytes,
            }),
            std::cmp::Ordering::Greater => Some(FrameProblem::Long {
                got: data.len(),
                expected: self.size_bytes,
            }),
            std::cmp::Ordering::Equal => None,
        };
        let mut mux_values = [0u64; MAX_MULTIPLEXORS];
        let mut mux_present: u32 = 0;
        let mut count = 0usize;
        for &i in &self.decode_order {
            let i = usize::from(i);
            let s = &self.signals[i];
            if let Some(cond) = &s.multiplexed_by {
                let slot = usize::from(cond.slot);
                if mux_present & (1 << slot) == 0 || !cond.selects(mux_values[slot]) {
                    continue;
                }
            }
            let Some(bits) = s.extract_bits(data) else {
                continue;
            };
            if let Some(slot) = s.mux_slot {
                let slot = usize::from(slot);
                mux_values[slot] = bits;
                mux_present |= 1 << slot;
                let known = &self.multiplexors[slot].known;
                // A length problem is reported first, as cantools checks the length first.
                if problem.is_none()
                    && !known.is_empty()
                    && !known.iter().any(|&(lo, hi)| lo <= bits && bits <= hi)
                {
                    problem = Some(FrameProblem::UnknownMuxValue {
                        switch: i,
                        value: bits,
                    });
                }
            }
            let raw = s.raw_from_bits(bits);
            sink(
                i,
                s,
                SignalValue {
                    raw,
                    physical: s.physical(raw),
                },
            );
            count += 1;
        }
        Decoded {
            message: self,
            signals: count,
            problem,
        }
    }

    /// Decodes a payload into `out`, indexed by signal index: `Some` for each signal present,
    /// `None` for the others. `out` should have at least `signals.len()` slots; signals past
    /// its end are skipped.
    pub fn decode_to_slice<'d>(
        &'d self,
        data: &[u8],
        out: &mut [Option<SignalValue>],
    ) -> Decoded<'d> {
        for slot in out.iter_mut() {
            *slot = None;
        }
        self.decode(data, |i, _, v| {
            if let Some(slot) = out.get_mut(i) {
                *slot = Some(v);
            }
        })
    }
}

/// The decoder for one DBC file: messages by identifier, each with precomputed signal layouts.
#[derive(Debug, Clone)]
pub struct Dbc {
    source: String,
    messages: Vec<MessageDef>,
    /// Index + 1 into `messages` for each standard id (0: none).
    standard: Box<[u16]>,
    /// (id, index) for extended ids, sorted by id.
    extended: Vec<(u32, u16)>,
}

impl Dbc {
    /// Loads and checks a DBC file (UTF-8 or Windows-1252).
    pub fn from_file(path: &Path) -> Result<Self, DbcLoadError> {
        let name = path.display().to_string();
        let bytes = crate::limits::read_capped(path, crate::limits::MAX_DBC_BYTES, "DBC file")
            .map_err(|source| DbcLoadError::Read {
                path: name.clone(),
                source,
            })?;
        Self::from_bytes(&bytes, &name)
    }

    /// Builds the decoder from the bytes of a DBC file (UTF-8 or Windows-1252), as
    /// [`Dbc::from_file`] does after reading; `source` names it in errors. Public so that the
    /// whole path from bytes can be tested without a file.
    pub fn from_bytes(bytes: &[u8], source: &str) -> Result<Self, DbcLoadError> {
        let text = match std::str::from_utf8(bytes) {
            Ok(t) => std::borrow::Cow::Borrowed(t),
            Err(_) => can_dbc::decode_cp1252(bytes).ok_or(DbcLoadError::Encoding {
                path: source.to_owned(),
            })?,
        };
        Self::from_text(&text, source)
    }

    /// Builds the decoder from DBC text; `source` names it in errors.
    pub fn from_text(text: &str, source: &str) -> Result<Self, DbcLoadError> {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        check_message_ids(text).map_err(|message| DbcLoadError::Parse {
            path: source.to_owned(),
            message,
        })?;
        let parsed = can_dbc::Dbc::try_from(text).map_err(|e| DbcLoadError::Parse {
            path: source.to_owned(),
            message: e.to_string(),
        })?;
        build(&parsed, source)
    }

    /// The file name (or the name given to [`Dbc::from_text`]).
    pub fn source(&self) -> &str {
        &self.source
    }

    /// All messages, in file order.
    pub fn messages(&self) -> &[MessageDef] {
        &self.messages
    }

    /// Largest number of signals in one message (to size decode buffers).
    pub fn max_signals(&self) -> usize {
        self.messages
            .iter()
            .map(|m| m.signals.len())
            .max()
            .unwrap_or(0)
    }

    /// Index of the message with this identifier.
    #[inline]
    pub fn message_index(&self, id: u32, extended: bool) -> Option<usize> {
        if extended {
            self.extended
                .binary_search_by_key(&id, |&(k, _)| k)
                .ok()
                .map(|i| usize::from(self.extended[i].1))
        } else {
            match self.standard.get(id as usize) {
                Some(&n) if n != 0 => Some(usize::from(n - 1)),
                _ => None,
            }
        }
    }

    /// The message with this identifier.
    #[inline]
    pub fn message(&self, id: u32, extended: bool) -> Option<&MessageDef> {
        self.message_index(id, extended).map(|i| &self.messages[i])
    }

    /// The message with this identifier value whatever its width, standard first, the way
    /// cantools matches candump lines (it ignores the extended flag).
    pub fn message_any_width(&self, id: u32) -> Option<&MessageDef> {
        self.message(id, false).or_else(|| self.message(id, true))
    }

    /// The message with this name.
    pub fn message_by_name(&self, name: &str) -> Option<&MessageDef> {
        self.messages.iter().find(|m| m.name == name)
    }

    /// Decodes a frame, passing `(signal index, signal, value)` for each signal present to
    /// `sink`. `Err` means nothing was decoded (unknown id, remote or error frame).
    #[inline]
    pub fn decode<'d, F>(&'d self, frame: &CanFrame, sink: F) -> Result<Decoded<'d>, DecodeError>
    where
        F: FnMut(usize, &'d SignalDef, SignalValue),
    {
        if frame.is_error() {
            return Err(DecodeError::NotDataFrame {
                id: frame.id(),
                kind: "error",
            });
        }
        if frame.is_remote() {
            return Err(DecodeError::NotDataFrame {
                id: frame.id(),
                kind: "remote",
            });
        }
        self.decode_data(frame.id(), frame.is_extended(), frame.data(), sink)
    }

    /// Decodes a payload given its identifier (see [`Dbc::decode`]).
    #[inline]
    pub fn decode_data<'d, F>(
        &'d self,
        id: u32,
        extended: bool,
        data: &[u8],
        sink: F,
    ) -> Result<Decoded<'d>, DecodeError>
    where
        F: FnMut(usize, &'d SignalDef, SignalValue),
    {
        match self.message(id, extended) {
            Some(m) => Ok(m.decode(data, sink)),
            None => Err(DecodeError::UnknownId { id, extended }),
        }
    }
}

/// Keywords of the DBC grammar that a message identifier follows (`CM_ 123 "..."` is a
/// message comment without `BO_`).
const ID_KEYWORDS: [&str; 8] = [
    "BO_",
    "SG_",
    "CM_",
    "VAL_",
    "SG_MUL_VAL_",
    "SIG_VALTYPE_",
    "SIG_GROUP_",
    "BO_TX_BU_",
];

/// Refuses message identifiers that `can-dbc` would silently change: it keeps the low 16 bits
/// of a standard id (`BO_ 65827` becomes 0x123) and drops bits 29 and 30 of an extended one
/// (`BO_ 4294967295` becomes 0x1FFFFFFF), so a typo would decode some other message's frames.
///
/// Scans words as the grammar sees them (quoted strings skipped, blanks and line breaks
/// anywhere, `BO_0496` allowed) and checks every number that follows a keyword of
/// [`ID_KEYWORDS`]; the error gives the line.
fn check_message_ids(text: &str) -> Result<(), String> {
    let b = text.as_bytes();
    let mut i = 0;
    let mut line = 1usize;
    let mut after_keyword = false;
    while i < b.len() {
        let c = b[i];
        if c == b'"' {
            // A string runs to the next quote not escaped by a backslash.
            i += 1;
            while i < b.len() && b[i] != b'"' {
                if b[i] == b'\\' && b.get(i + 1) == Some(&b'"') {
                    i += 1;
                }
                line += usize::from(b[i] == b'\n');
                i += 1;
            }
            i += 1;
            after_keyword = false;
        } else if c.is_ascii_alphanumeric() || c == b'_' {
            let start = i;
            while i < b.len() && (b[i].is_ascii_alphanumeric() || b[i] == b'_') {
                i += 1;
            }
            let word = &text[start..i];
            let digits = |w: &str| !w.is_empty() && w.bytes().all(|d| d.is_ascii_digit());
            let id = if after_keyword && digits(word) {
                Some(word)
            } else {
                ID_KEYWORDS
                    .iter()
                    .find_map(|k| word.strip_prefix(k))
                    .filter(|w| digits(w))
            };
            if let Some(id) = id {
                check_message_id(id, line)?;
            }
            after_keyword = ID_KEYWORDS.contains(&word);
        } else {
            line += usize::from(c == b'\n');
            if !c.is_ascii_whitespace() {
                after_keyword = false;
            }
            i += 1;
        }
    }
    Ok(())
}

/// One identifier of [`check_message_ids`], as written (decimal digits).
fn check_message_id(digits: &str, line: usize) -> Result<(), String> {
    // Past u32, which can-dbc reports itself.
    let Ok(v) = digits.parse::<u32>() else {
        return Ok(());
    };
    let wrapped = if v & 1 << 31 == 0 {
        v > u32::from(u16::MAX)
    } else {
        v & 0x6000_0000 != 0
    };
    if wrapped {
        return Err(format!(
            "line {line}: message identifier {v} is out of range (a standard identifier is 0 to 2047, an extended one 2147483648 plus 0 to 536870911)"
        ));
    }
    Ok(())
}

fn message_id_parts(id: MessageId) -> (u32, bool) {
    match id {
        MessageId::Standard(v) => (u32::from(v), false),
        MessageId::Extended(v) => (v, true),
    }
}

fn numeric(v: &NumericValue) -> f64 {
    match *v {
        NumericValue::Uint(u) => u as f64,
        NumericValue::Int(i) => i as f64,
        NumericValue::Double(d) => d,
    }
}

fn attr_u32(v: Option<&AttributeValue>) -> Option<u32> {
    let n = match v? {
        AttributeValue::Uint(u) => u32::try_from(*u).ok()?,
        AttributeValue::Int(i) => u32::try_from(*i).ok()?,
        AttributeValue::Double(d) if *d >= 0.0 && *d < 4e9 => *d as u32,
        _ => return None,
    };
    (n > 0).then_some(n)
}

fn build(parsed: &can_dbc::Dbc, source: &str) -> Result<Dbc, DbcLoadError> {
    let mut choices: HashMap<(MessageId, &str), Vec<(i64, String)>> = HashMap::new();
    for vd in &parsed.value_descriptions {
        if let ValueDescription::Signal {
            message_id,
            name,
            value_descriptions,
        } = vd
        {
            let list = value_descriptions
                .iter()
                .map(|d| (d.id, d.description.clone()))
                .collect();
            choices.insert((*message_id, name.as_str()), list);
        }
    }
    let mut float_types: HashMap<(MessageId, &str), SignalExtendedValueType> = HashMap::new();
    for t in &parsed.signal_extended_value_type_list {
        float_types.insert(
            (t.message_id, t.signal_name.as_str()),
            t.signal_extended_value_type,
        );
    }
    let mut msg_comments: HashMap<MessageId, &str> = HashMap::new();
    let mut sig_comments: HashMap<(MessageId, &str), &str> = HashMap::new();
    for c in &parsed.comments {
        match c {
            Comment::Message { id, comment } => {
                msg_comments.insert(*id, comment.as_str());
            }
            Comment::Signal {
                message_id,
                name,
                comment,
            } => {
                sig_comments.insert((*message_id, name.as_str()), comment.as_str());
            }
            _ => {}
        }
    }

    let mut messages = Vec::with_capacity(parsed.messages.len());
    let mut standard = vec![0u16; CAN_SFF_MASK as usize + 1].into_boxed_slice();
    let mut extended = Vec::new();
    for m in &parsed.messages {
        if m.name == "VECTOR__INDEPENDENT_SIG_MSG" {
            continue; // Vector's holder for unattached signals, not a real message.
        }
        let (id, is_ext) = message_id_parts(m.id);
        let msg_err = |what: String| DbcLoadError::Message {
            path: source.to_owned(),
            message: m.name.clone(),
            id,
            what,
        };
        if !is_ext && id > CAN_SFF_MASK {
            return Err(msg_err(
                "standard identifier above 0x7FF (set bit 31 for an extended one)".into(),
            ));
        }
        if m.size > CANFD_MAX_LEN as u64 {
            return Err(msg_err(format!(
                "length {} bytes (at most 64, CAN FD)",
                m.size
            )));
        }
        let index = messages.len();
        if index >= usize::from(u16::MAX) {
            return Err(msg_err("more than 65534 messages".into()));
        }
        let def = build_message(
            parsed,
            m,
            id,
            is_ext,
            source,
            &choices,
            &float_types,
            &sig_comments,
        )?;
        let mut def = def;
        def.comment = msg_comments.get(&m.id).map(|c| c.to_string());
        if is_ext {
            if extended.iter().any(|&(k, _)| k == id) {
                return Err(msg_err("identifier defined twice".into()));
            }
            extended.push((id, index as u16));
        } else {
            if standard[id as usize] != 0 {
                return Err(msg_err("identifier defined twice".into()));
            }
            standard[id as usize] = index as u16 + 1;
        }
        messages.push(def);
    }
    extended.sort_unstable();
    Ok(Dbc {
        source: source.to_owned(),
        messages,
        standard,
        extended,
    })
}

#[allow(clippy::too_many_arguments)]
fn build_message(
    parsed: &can_dbc::Dbc,
    m: &can_dbc::Message,
    id: u32,
    is_ext: bool,
    source: &str,
    choices: &HashMap<(MessageId, &str), Vec<(i64, String)>>,
    float_types: &HashMap<(MessageId, &str), SignalExtendedValueType>,
    sig_comments: &HashMap<(MessageId, &str), &str>,
) -> Result<MessageDef, DbcLoadError> {
    let sig_err = |signal: &str, what: String| DbcLoadError::Signal {
        path: source.to_owned(),
        message: m.name.clone(),
        signal: signal.to_owned(),
        what,
    };
    let mut signals = Vec::with_capacity(m.signals.len());
    let mut signal_comments = Vec::with_capacity(m.signals.len());
    for s in &m.signals {
        if signals.iter().any(|d: &SignalDef| d.name == s.name) {
            return Err(sig_err(
                &s.name,
                "signal defined twice in the message".into(),
            ));
        }
        let order = match s.byte_order {
            DbcByteOrder::LittleEndian => ByteOrder::LittleEndian,
            DbcByteOrder::BigEndian => ByteOrder::BigEndian,
        };
        let vt = match float_types.get(&(m.id, s.name.as_str())) {
            Some(SignalExtendedValueType::IEEEfloat32Bit) => ValueType::Float32,
            Some(SignalExtendedValueType::IEEEdouble64bit) => ValueType::Float64,
            _ => match s.value_type {
                DbcValueType::Signed => ValueType::Signed,
                DbcValueType::Unsigned => ValueType::Unsigned,
            },
        };
        let mut def = SignalDef::new(
            s.name.clone(),
            s.start_bit,
            s.size,
            order,
            vt,
            s.factor,
            s.offset,
            numeric(&s.min),
            numeric(&s.max),
            s.unit.clone(),
        )
        .map_err(|what| sig_err(&s.name, what))?;
        if let Some(list) = choices.get(&(m.id, s.name.as_str())) {
            let mut list = list.clone();
            list.sort_by_key(|(v, _)| *v);
            list.dedup_by_key(|(v, _)| *v);
            def.choices = list;
        }
        def.is_multiplexor = matches!(
            s.multiplexer_indicator,
            MultiplexIndicator::Multiplexor
                | MultiplexIndicator::MultiplexorAndMultiplexedSignal(_)
        );
        signals.push(def);
        signal_comments.push(
            sig_comments
                .get(&(m.id, s.name.as_str()))
                .map(|c| c.to_string()),
        );
    }

    // Multiplexing: which switch and which values select each multiplexed signal.
    let plain_switches: Vec<usize> = m
        .signals
        .iter()
        .enumerate()
        .filter(|(_, s)| s.multiplexer_indicator == MultiplexIndicator::Multiplexor)
        .map(|(i, _)| i)
        .collect();
    let mut slots: Vec<usize> = Vec::new();
    for (i, s) in m.signals.iter().enumerate() {
        let k = match s.multiplexer_indicator {
            MultiplexIndicator::MultiplexedSignal(k)
            | MultiplexIndicator::MultiplexorAndMultiplexedSignal(k) => k,
            _ => continue,
        };
        let ext = parsed
            .extended_multiplex
            .iter()
            .find(|e| e.message_id == m.id && e.signal_name == s.name);
        let (switch, ranges) = match ext {
            Some(e) => {
                let sw = m
                    .signals
                    .iter()
                    .position(|x| x.name == e.multiplexor_signal_name)
                    .ok_or_else(|| {
                        sig_err(
                            &s.name,
                            format!(
                                "SG_MUL_VAL_ names multiplexor {} which is not in the message",
                                e.multiplexor_signal_name
                            ),
                        )
                    })?;
                let ranges: Vec<(u64, u64)> = e
                    .mappings
                    .iter()
                    .map(|r| (r.min_value, r.max_value))
                    .collect();
                (sw, ranges)
            }
            None => match plain_switches.as_slice() {
                [sw] => (*sw, vec![(k, k)]),
                [] => {
                    return Err(sig_err(
                        &s.name,
                        "multiplexed signal but the message has no multiplexor (M)".into(),
                    ))
                }
                _ => {
                    return Err(sig_err(
                        &s.name,
                        "several multiplexors and no SG_MUL_VAL_ entry for this signal".into(),
                    ))
                }
            },
        };
        if switch == i {
            return Err(sig_err(&s.name, "multiplexed by itself".into()));
        }
        if !signals[switch].is_multiplexor {
            return Err(sig_err(
                &s.name,
                format!(
                    "multiplexed by {}, which is not marked as a multiplexor",
                    signals[switch].name
                ),
            ));
        }
        let slot = match slots.iter().position(|&x| x == switch) {
            Some(p) => p,
            None => {
                if slots.len() == MAX_MULTIPLEXORS {
                    return Err(sig_err(&s.name, "more than 32 multiplexors".into()));
                }
                slots.push(switch);
                slots.len() - 1
            }
        };
        signals[i].multiplexed_by = Some(MuxCondition {
            switch,
            ranges,
            slot: slot as u8,
        });
    }
    // Switches without multiplexed signals still get a slot: cantools checks their value
    // against their value table.
    for (i, s) in signals.iter().enumerate() {
        if s.is_multiplexor && !s.choices.is_empty() && !slots.contains(&i) {
            if slots.len() == MAX_MULTIPLEXORS {
                return Err(sig_err(&s.name, "more than 32 multiplexors".into()));
            }
            slots.push(i);
        }
    }
    let mut multiplexors = Vec::with_capacity(slots.len());
    for (slot, &sw) in slots.iter().enumerate() {
        signals[sw].mux_slot = Some(slot as u8);
        // Values cantools accepts: those of the multiplexed signals, and those named in the
        // switch's own value table.
        let mut known: Vec<(u64, u64)> = signals
            .iter()
            .filter_map(|s| s.multiplexed_by.as_ref())
            .filter(|c| c.switch == sw)
            .flat_map(|c| c.ranges.iter().copied())
            .chain(
                signals[sw]
                    .choices
                    .iter()
                    .filter_map(|&(v, _)| u64::try_from(v).ok())
                    .map(|v| (v, v)),
            )
            .collect();
        known.sort_unstable();
        let mut merged: Vec<(u64, u64)> = Vec::with_capacity(known.len());
        for (lo, hi) in known {
            match merged.last_mut() {
                Some(last) if lo <= last.1.saturating_add(1) => last.1 = last.1.max(hi),
                _ => merged.push((lo, hi)),
            }
        }
        multiplexors.push(MuxInfo {
            signal: sw,
            known: merged,
        });
    }

    // Decode order: every switch before the signals it selects.
    let n = signals.len();
    let mut placed = vec![false; n];
    let mut decode_order: Vec<u16> = Vec::with_capacity(n);
    while decode_order.len() < n {
        let before = decode_order.len();
        for i in 0..n {
            if placed[i] {
                continue;
            }
            let ready = match &signals[i].multiplexed_by {
                None => true,
                Some(c) => placed[c.switch],
            };
            if ready {
                placed[i] = true;
                decode_order.push(i as u16);
            }
        }
        if decode_order.len() == before {
            let stuck = (0..n).find(|&i| !placed[i]).unwrap_or(0);
            return Err(sig_err(
                &signals[stuck].name,
                "multiplexors select each other in a cycle".into(),
            ));
        }
    }
    let mut display_order: Vec<u16> = (0..n as u16).collect();
    display_order.sort_by_key(|&i| signals[usize::from(i)].sort_bit());

    let cycle_time_ms = attr_u32(parsed.resolved_message_attribute(m.id, "GenMsgCycleTime"));
    Ok(MessageDef {
        id,
        extended: is_ext,
        name: m.name.clone(),
        size_bytes: m.size as usize,
        transmitter: m.transmitter.clone(),
        cycle_time_ms,
        comment: None,
        signals,
        signal_comments,
        decode_order,
        display_order,
        multiplexors,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Identifiers that can-dbc would wrap or mask are refused with their line (found by
    /// tests/fuzz.rs: `BO_ 4294967295` decoded as extended 0x1FFFFFFF).
    #[test]
    fn out_of_range_message_ids_are_refused_not_wrapped() {
        for (line, bad) in [
            ("BO_ 65827 Wrapped: 8 ECU", "65827"),
            ("BO_ 4294967295 Masked: 8 ECU", "4294967295"),
            ("BO_ 2684354560 Masked: 8 ECU", "2684354560"),
        ] {
            let text = format!("VERSION \"\"\n\nNS_ :\n\nBS_:\n\nBU_: ECU\n\n{line}\n");
            let e = Dbc::from_text(&text, "ids.dbc").unwrap_err().to_string();
            assert!(
                e.starts_with("ids.dbc: DBC syntax error: line 9: message identifier ")
                    && e.contains(bad),
                "{e}"
            );
        }
        let e = Dbc::from_text(
            "VERSION \"\"\n\nNS_ :\n\nBS_:\n\nBU_: ECU\n\nBO_065827 NoBlank: 8 ECU\n",
            "ids.dbc",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("line 9: message identifier 65827"), "{e}");
        // Several statements on one line, and an id inside a comment that is no id.
        let e = Dbc::from_text(
            "VERSION \"\"\n\nNS_ :\n\nBS_:\n\nBU_: ECU\n\nCM_ \"BO_ 99999\";\nVAL_TABLE_ T ; BO_ 99999 Same: 8 ECU\n",
            "ids.dbc",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("line 10: message identifier 99999"), "{e}");
        let text = "VERSION \"\"\n\nNS_ :\n\nBS_:\n\nBU_: ECU\n\nBO_ 2047 Top: 8 ECU\nBO_ 2684354559 Ext: 8 ECU\nCM_ BO_ 131072 \"wrapped\";\n";
        let e = Dbc::from_text(text, "ids.dbc").unwrap_err().to_string();
        assert!(e.contains("line 11: message identifier 131072"), "{e}");
        let ok = text.replace("131072", "2047");
        let d = Dbc::from_text(&ok, "ids.dbc").unwrap();
        assert_eq!(
            d.message(0x7FF, false).unwrap().comment.as_deref(),
            Some("wrapped")
        );
        assert!(d.message(0x1FFF_FFFF, true).is_some());
    }

    const TEST_DBC: &str = r#"VERSION ""

NS_ :

BS_:

BU_: ECU LOGGER

BO_ 496 ExampleMessage: 8 ECU
 SG_ Enable : 7|1@0+ (1,0) [0|0] "-" LOGGER
 SG_ AverageRadius : 6|6@0+ (0.1,0) [0|5] "m" LOGGER
 SG_ Temperature : 0|12@0- (0.01,250) [229.53|270.47] "degK" LOGGER

BO_ 2147488310 ExtMux: 8 ECU
 SG_ Mux M : 0|4@1+ (1,0) [0|15] "" LOGGER
 SG_ ChanA m0 : 8|16@1- (0.1,0) [-3276.8|3276.7] "degC" LOGGER
 SG_ ChanB m1 : 8|16@1+ (2,10) [0|0] "rpm" LOGGER
 SG_ Always : 56|8@1+ (1,0) [0|0] "" LOGGER

BO_ 100 FdMsg: 64 ECU
 SG_ Last : 511|8@0+ (1,0) [0|0] "" LOGGER
 SG_ First : 0|8@1+ (1,0) [0|0] "" LOGGER
 SG_ Flt : 8|32@1- (1,0) [0|0] "x" LOGGER

BO_ 200 Nested: 8 ECU
 SG_ Top M : 0|2@1+ (1,0) [0|3] "" LOGGER
 SG_ Sub m1M : 8|4@1+ (1,0) [0|15] "" LOGGER
 SG_ Leaf m3 : 16|8@1+ (1,0) [0|0] "" LOGGER
 SG_ Other m2 : 16|8@1+ (1,0) [0|0] "" LOGGER

VAL_ 496 Enable 0 "Disabled" 1 "Enabled" ;
VAL_ 2147488310 Mux 0 "Zero" 1 "One" ;
SIG_VALTYPE_ 100 Flt : 1;
SG_MUL_VAL_ 200 Sub Top 1-1;
SG_MUL_VAL_ 200 Leaf Sub 3-5;
SG_MUL_VAL_ 200 Other Top 2-2;
"#;

    fn db() -> Dbc {
        Dbc::from_text(TEST_DBC, "test.dbc").unwrap()
    }

    fn collect(
        d: &Dbc,
        id: u32,
        ext: bool,
        data: &[u8],
    ) -> (Vec<(String, f64)>, Option<FrameProblem>) {
        let mut out = Vec::new();
        let r = d
            .decode_data(id, ext, data, |_, s, v| {
                out.push((s.name.clone(), v.physical))
            })
            .unwrap();
        (out, r.problem)
    }

    #[test]
    fn motorola_signed_and_scaled() {
        let d = db();
        let (v, p) = collect(
            &d,
            0x1F0,
            false,
            &[0x81, 0x23, 0x45, 0x67, 0x89, 0xAB, 0xCD, 0xEF],
        );
        assert_eq!(p, None);
        assert_eq!(v[0], ("Enable".into(), 1.0));
        assert_eq!(v[1], ("AverageRadius".into(), 0.0));
        // cantools: 232.34 (raw -1766 * 0.01 + 250)
        assert_eq!(v[2].1, -1766.0 * 0.01 + 250.0);
        let m = d.message(0x1F0, false).unwrap();
        assert_eq!(
            m.signals[0].choice(super::super::signal::RawValue::Unsigned(1)),
            Some("Enabled")
        );
    }

    #[test]
    fn extended_ids_have_bit_31_masked() {
        let d = db();
        let m = d.message(0x1236, true).expect("extended message");
        assert!(m.extended);
        assert!(d.message(0x1236, false).is_none());
        assert_eq!(d.message_any_width(0x1236).unwrap().name, "ExtMux");
        assert!(matches!(
            d.decode_data(0x1236, false, &[0; 8], |_, _, _| {}),
            Err(DecodeError::UnknownId {
                id: 0x1236,
                extended: false
            })
        ));
    }

    #[test]
    fn simple_multiplexing() {
        let d = db();
        let (v, p) = collect(&d, 0x1236, true, &[0x00, 0xFF, 0x7F, 0, 0, 0, 0, 0xAA]);
        assert_eq!(p, None);
        let names: Vec<&str> = v.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names, ["Mux", "ChanA", "Always"]);
        assert_eq!(v[1].1, 32767.0 * 0.1);
        let (v, _) = collect(&d, 0x1236, true, &[0x01, 0xFF, 0x7F, 0, 0, 0, 0, 0xAA]);
        assert_eq!(v[1], ("ChanB".into(), 65544.0));
        let (v, p) = collect(&d, 0x1236, true, &[0x05, 0xFF, 0x7F, 0, 0, 0, 0, 0xAA]);
        assert_eq!(v.len(), 2);
        let m = d.message(0x1236, true).unwrap();
        assert_eq!(
            p,
            Some(FrameProblem::UnknownMuxValue {
                switch: 0,
                value: 5
            })
        );
        assert_eq!(m.multiplexor_values(0), vec![0, 1]);
    }

    #[test]
    fn nested_extended_multiplexing() {
        let d = db();
        let (v, p) = collect(&d, 200, false, &[0x01, 0x04, 0x77, 0, 0, 0, 0, 0]);
        assert_eq!(p, None);
        let names: Vec<&str> = v.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names, ["Top", "Sub", "Leaf"]);
        let (v, _) = collect(&d, 200, false, &[0x02, 0x04, 0x77, 0, 0, 0, 0, 0]);
        let names: Vec<&str> = v.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names, ["Top", "Other"]);
        let (_, p) = collect(&d, 200, false, &[0x01, 0x09, 0x77, 0, 0, 0, 0, 0]);
        assert_eq!(
            p,
            Some(FrameProblem::UnknownMuxValue {
                switch: 1,
                value: 9
            })
        );
    }

    #[test]
    fn fd_64_byte_frames_and_floats() {
        let d = db();
        let mut data = [0u8; 64];
        data[0] = 7;
        data[1..5].copy_from_slice(&(-1.5f32).to_le_bytes());
        data[63] = 0x42;
        let (v, p) = collect(&d, 100, false, &data);
        assert_eq!(p, None);
        assert_eq!(
            v,
            [
                ("Last".into(), 66.0),
                ("First".into(), 7.0),
                ("Flt".into(), -1.5)
            ]
        );
        assert!(d.message(100, false).unwrap().is_fd());
    }

    #[test]
    fn short_frames_decode_what_fits() {
        let d = db();
        let (v, p) = collect(&d, 100, false, &[7, 0, 0, 0, 0]);
        assert_eq!(
            p,
            Some(FrameProblem::Short {
                got: 5,
                expected: 64
            })
        );
        let names: Vec<&str> = v.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names, ["First", "Flt"]);
        let r = d.decode_data(100, false, &[7], |_, _, _| {}).unwrap();
        let e = r.error().unwrap().to_string();
        assert!(
            e.contains("0x64") && e.contains("FdMsg") && e.contains("1 data bytes"),
            "{e}"
        );
        let (_, p) = collect(&d, 0x1F0, false, &[0; 9]);
        assert_eq!(
            p,
            Some(FrameProblem::Long {
                got: 9,
                expected: 8
            })
        );
    }

    #[test]
    fn remote_error_and_unknown_frames_are_errors() {
        let d = db();
        let r = CanFrame::new_remote(0x1F0, false, 8).unwrap();
        assert!(matches!(
            d.decode(&r, |_, _, _| {}),
            Err(DecodeError::NotDataFrame { .. })
        ));
        let e = CanFrame::new_error(0x1F0, &[0; 8]).unwrap();
        assert!(matches!(
            d.decode(&e, |_, _, _| {}),
            Err(DecodeError::NotDataFrame { .. })
        ));
        let u = CanFrame::new_classic(0x7FF, false, &[]).unwrap();
        let err = d.decode(&u, |_, _, _| {}).unwrap_err();
        assert_eq!(
            err.to_string(),
            "frame 0x7FF (standard): identifier not in the DBC"
        );
    }

    #[test]
    fn display_order_is_cantools_start_bit_order() {
        let d = db();
        let m = d.message_by_name("FdMsg").unwrap();
        let names: Vec<&str> = m
            .display_order()
            .iter()
            .map(|&i| m.signals[usize::from(i)].name.as_str())
            .collect();
        assert_eq!(names, ["First", "Flt", "Last"]);
    }

    #[test]
    fn load_errors_name_file_message_and_signal() {
        let bad = TEST_DBC.replace("SG_ First : 0|8@1+", "SG_ First : 0|0@1+");
        let e = Dbc::from_text(&bad, "x.dbc").unwrap_err().to_string();
        assert!(e.starts_with("x.dbc: message FdMsg, signal First:"), "{e}");
        let bad = TEST_DBC.replace("BO_ 100 FdMsg: 64", "BO_ 100 FdMsg: 65");
        let e = Dbc::from_text(&bad, "x.dbc").unwrap_err().to_string();
        assert!(e.contains("FdMsg") && e.contains("64"), "{e}");
        let bad = TEST_DBC.replace("BO_ 200 Nested", "BO_ 496 Nested");
        let e = Dbc::from_text(&bad, "x.dbc").unwrap_err().to_string();
        assert!(e.contains("twice"), "{e}");
        let e = Dbc::from_text("BO_ nonsense", "y.dbc")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("y.dbc: DBC syntax error"), "{e}");
    }

    #[test]
    fn decode_to_slice_fills_by_index() {
        let d = db();
        let m = d.message(0x1236, true).unwrap();
        let mut buf = vec![None; d.max_signals()];
        let r = m.decode_to_slice(&[0x01, 0x05, 0x00, 0, 0, 0, 0, 0x10], &mut buf);
        assert_eq!(r.signals, 3);
        assert!(buf[1].is_none());
        assert_eq!(buf[2].unwrap().physical, 20.0);
        assert_eq!(buf[3].unwrap().physical, 16.0);
    }
}
