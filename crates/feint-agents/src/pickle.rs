//! A reader of Python pickles that never executes them: the agent-zoo files
//! (one 1-D float32 numpy array each, protocol 3) and the stable-baselines 2
//! files of Guo et al.'s released adversaries ([`crate::sb2`]: protocol 3
//! and 4, cloudpickle). The reader runs the pickle virtual machine for the
//! protocol-2 to 4 opcodes that data needs, building an arena of inert
//! values: a `GLOBAL` is only a (module, name) pair, a `REDUCE`/`NEWOBJ` only
//! records the callable, its arguments and the `BUILD` state it was given,
//! so a pickle that names `os.system` builds a value describing that call
//! and nothing runs. Callers then walk the tree ([`Pickle::root`],
//! [`Node`]) and check the structure they expect, reading a numpy array's
//! shape and dtype from the pickle instead of trusting byte offsets. Every
//! malformed, truncated or unexpected input ends in a [`PickleError`], never
//! a panic; integrity (hashes) is the asset layer's business, not this one's.

use std::collections::HashMap;

/// Why a pickle could not be read as a float32 array.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PickleError {
    #[error("pickle is truncated: the {opcode} opcode at byte {offset} runs past the end of the data")]
    Truncated { opcode: &'static str, offset: usize },
    #[error("pickle ends at byte {0} without a STOP opcode (truncated?)")]
    MissingStop(usize),
    #[error("pickle opcode 0x{opcode:02x} at byte {offset} is not supported by this reader")]
    UnsupportedOpcode { opcode: u8, offset: usize },
    #[error("malformed pickle: {reason} (opcode {opcode} at byte {offset})")]
    Malformed { opcode: &'static str, offset: usize, reason: String },
    #[error("pickle does not hold a 1-D numpy array: {0}")]
    NotAnArray(String),
    #[error("numpy array has dtype '{0}'; this reader takes little-endian float32 ('<f4') and float64 ('<f8')")]
    UnsupportedDtype(String),
    #[error("numpy array of {elements} values needs {expected} bytes of data, the pickle holds {actual}")]
    LengthMismatch { elements: u64, expected: u64, actual: usize },
    #[error("unexpected pickle structure: {0}")]
    Structure(String),
}

/// Parses `bytes` as a pickled 1-D little-endian float32 numpy array and
/// returns its elements.
pub fn load_f32_array(bytes: &[u8]) -> Result<Vec<f32>, PickleError> {
    let (values, root) = Machine::new(bytes).run()?;
    values.f32_array(root)
}

/// A parsed pickle: the inert values it built and the one `STOP` returned.
pub struct Pickle<'a> {
    values: Values<'a>,
    root: Id,
}

impl<'a> Pickle<'a> {
    /// Runs the pickle machine over `bytes` (nothing it names is imported or called).
    pub fn parse(bytes: &'a [u8]) -> Result<Pickle<'a>, PickleError> {
        let (values, root) = Machine::new(bytes).run()?;
        Ok(Pickle { values, root })
    }

    /// The value the pickle returns.
    pub fn root(&self) -> Node<'_, 'a> {
        Node { values: &self.values, id: self.root }
    }
}

/// A numpy array read from a pickle: little-endian `f4` or `f8` data, C order.
#[derive(Debug, Clone, PartialEq)]
pub struct NdArray {
    pub shape: Vec<usize>,
    /// The elements in C (row-major) order, widened to f64 when the dtype is `f8`.
    pub data: Vec<f64>,
    /// Whether the dtype was `f4` (so `data` holds float32 values exactly).
    pub float32: bool,
}

impl NdArray {
    /// The elements as float32 (exact for an `f4` array).
    pub fn to_f32(&self) -> Vec<f32> {
        self.data.iter().map(|&x| x as f32).collect()
    }
}

/// One value of a [`Pickle`], to be checked against the structure a caller expects.
#[derive(Clone, Copy)]
pub struct Node<'p, 'a> {
    values: &'p Values<'a>,
    id: Id,
}

impl<'p, 'a> Node<'p, 'a> {
    fn at(&self, id: Id) -> Node<'p, 'a> {
        Node { values: self.values, id }
    }

    fn value(&self) -> &'p Value<'a> {
        &self.values.0[self.id]
    }

    /// What the value is, in a few words, for error messages.
    pub fn describe(&self) -> String {
        self.values.describe(self.id)
    }

    /// The items of a tuple or a list.
    pub fn items(&self) -> Option<Vec<Node<'p, 'a>>> {
        match self.value() {
            Value::Tuple(items) | Value::List(items) => Some(items.iter().map(|&i| self.at(i)).collect()),
            _ => None,
        }
    }

    /// The value under the string key `key` of a dict.
    pub fn get(&self, key: &str) -> Option<Node<'p, 'a>> {
        match self.value() {
            Value::Dict(pairs) => pairs
                .iter()
                .rev()
                .find(|(k, _)| matches!(self.values.0[*k], Value::Str(s) if s == key))
                .map(|&(_, v)| self.at(v)),
            _ => None,
        }
    }

    /// A Python int, float or bool as f64.
    pub fn number(&self) -> Option<f64> {
        match *self.value() {
            Value::Int(i) => Some(i as f64),
            Value::Float(x) => Some(x),
            Value::Bool(b) => Some(f64::from(u8::from(b))),
            _ => None,
        }
    }

    pub fn str(&self) -> Option<&'a str> {
        match *self.value() {
            Value::Str(s) => Some(s),
            _ => None,
        }
    }

    /// For an object built by a call (`REDUCE`, `NEWOBJ`), the `module.name`
    /// of the class it makes: the callable itself, or the class handed to
    /// `copyreg._reconstructor` / `copy_reg._reconstructor`.
    pub fn class(&self) -> Option<String> {
        let Value::Object { callable, args, .. } = *self.value() else { return None };
        let global = |id: Id| match self.values.0[id] {
            Value::Global { module, name } => Some((module, name)),
            _ => None,
        };
        let (module, name) = global(callable)?;
        if name == "_reconstructor" && matches!(module, "copyreg" | "copy_reg") {
            let first = *self.at(args).items()?.first()?;
            let (m, n) = global(first.id)?;
            return Some(format!("{m}.{n}"));
        }
        Some(format!("{module}.{name}"))
    }

    /// The `BUILD` state of an object built by a call.
    pub fn state(&self) -> Option<Node<'p, 'a>> {
        match *self.value() {
            Value::Object { state: Some(s), .. } => Some(self.at(s)),
            _ => None,
        }
    }

    /// A numpy array (`numpy.core.multiarray._reconstruct` with its `BUILD`
    /// state) of dtype `<f4` or `<f8` in C order, or a numpy scalar of those
    /// dtypes (`numpy.core.multiarray.scalar`) as an array of shape `[]`.
    pub fn ndarray(&self) -> Result<NdArray, PickleError> {
        self.values.ndarray(self.id)
    }
}

type Id = usize;

/// One value the pickle built. Containers refer to other values by arena index,
/// so sharing (memo) and mutation (`APPEND`, `BUILD`) behave as in Python, and
/// dropping never recurses however deeply the input nests.
#[derive(Debug)]
enum Value<'a> {
    None,
    Bool(bool),
    Int(i64),
    Float(f64),
    Bytes(&'a [u8]),
    Str(&'a str),
    Tuple(Vec<Id>),
    List(Vec<Id>),
    Dict(Vec<(Id, Id)>),
    Global {
        module: &'a str,
        name: &'a str,
    },
    /// The result of `REDUCE` (`callable(*args)`), with the state `BUILD` gave it.
    Object {
        callable: Id,
        args: Id,
        state: Option<Id>,
    },
}

struct Values<'a>(Vec<Value<'a>>);

/// The pickle virtual machine: value stack, MARK positions and memo.
struct Machine<'a> {
    data: &'a [u8],
    pos: usize,
    /// Name and offset of the opcode being executed, for error messages.
    opcode: &'static str,
    offset: usize,
    values: Values<'a>,
    stack: Vec<Id>,
    marks: Vec<usize>,
    memo: HashMap<u32, Id>,
}

impl<'a> Machine<'a> {
    fn new(data: &'a [u8]) -> Self {
        Machine {
            data,
            pos: 0,
            opcode: "",
            offset: 0,
            values: Values(Vec::new()),
            stack: Vec::new(),
            marks: Vec::new(),
            memo: HashMap::new(),
        }
    }

    /// Runs to `STOP`, returning the arena and the value `STOP` popped.
    fn run(mut self) -> Result<(Values<'a>, Id), PickleError> {
        loop {
            self.offset = self.pos;
            let op = *self.data.get(self.pos).ok_or(PickleError::MissingStop(self.pos))?;
            self.pos += 1;
            self.opcode = opcode_name(op);
            match op {
                0x80 => {
                    // PROTO
                    let version = self.take(1)?[0];
                    if version > 5 {
                        return Err(self.malformed(format!("unknown protocol version {version}")));
                    }
                }
                0x95 => {
                    // FRAME: a length hint for buffered reading; nothing to do.
                    self.take(8)?;
                }
                b'c' => {
                    let module = self.line()?;
                    let name = self.line()?;
                    self.push(Value::Global { module, name });
                }
                0x93 => {
                    // STACK_GLOBAL: module and name from the stack, as strings.
                    let name = self.pop()?;
                    let module = self.pop()?;
                    match (&self.values.0[module], &self.values.0[name]) {
                        (&Value::Str(module), &Value::Str(name)) => self.push(Value::Global { module, name }),
                        _ => return Err(self.malformed("STACK_GLOBAL of values that are not strings".into())),
                    }
                }
                0x94 => {
                    // MEMOIZE: the top of the stack into the next memo slot.
                    let index = u32::try_from(self.memo.len())
                        .map_err(|_| self.malformed("more than 2^32 memo entries".into()))?;
                    self.memo_put(index)?;
                }
                b'0' => {
                    self.pop()?;
                }
                b'G' => {
                    let v = f64::from_be_bytes(self.array()?);
                    self.push(Value::Float(v));
                }
                b'q' => {
                    let index = self.take(1)?[0].into();
                    self.memo_put(index)?;
                }
                b'r' => {
                    let index = self.u32()?;
                    self.memo_put(index)?;
                }
                b'h' => {
                    let index = self.take(1)?[0].into();
                    self.memo_get(index)?;
                }
                b'j' => {
                    let index = self.u32()?;
                    self.memo_get(index)?;
                }
                b'(' => self.marks.push(self.stack.len()),
                b't' => {
                    let items = self.pop_mark()?;
                    self.push(Value::Tuple(items));
                }
                b')' => self.push(Value::Tuple(Vec::new())),
                0x85..=0x87 => {
                    let n = usize::from(op - 0x84);
                    let items = self.pop_n(n)?;
                    self.push(Value::Tuple(items));
                }
                b'J' => {
                    let v = i32::from_le_bytes(self.array()?);
                    self.push(Value::Int(v.into()));
                }
                b'K' => {
                    let v = self.take(1)?[0];
                    self.push(Value::Int(v.into()));
                }
                b'M' => {
                    let v = u16::from_le_bytes(self.array()?);
                    self.push(Value::Int(v.into()));
                }
                0x8a => {
                    // LONG1: little-endian two's complement of a given length.
                    let len = self.take(1)?[0].into();
                    let digits = self.take(len)?;
                    let v = long_value(digits).ok_or_else(|| self.malformed("integer wider than 64 bits".into()))?;
                    self.push(Value::Int(v));
                }
                b'C' => {
                    let len = self.take(1)?[0].into();
                    let bytes = self.take(len)?;
                    self.push(Value::Bytes(bytes));
                }
                b'B' => {
                    let len = self.len32()?;
                    let bytes = self.take(len)?;
                    self.push(Value::Bytes(bytes));
                }
                0x8c => {
                    let len = self.take(1)?[0].into();
                    let s = self.utf8(len)?;
                    self.push(Value::Str(s));
                }
                b'X' => {
                    let len = self.len32()?;
                    let s = self.utf8(len)?;
                    self.push(Value::Str(s));
                }
                0x88 => self.push(Value::Bool(true)),
                0x89 => self.push(Value::Bool(false)),
                b'N' => self.push(Value::None),
                // REDUCE (callable(*args)) and NEWOBJ (cls.__new__(cls, *args)):
                // recorded, never called.
                b'R' | 0x81 => {
                    let args = self.pop()?;
                    let callable = self.pop()?;
                    self.push(Value::Object { callable, args, state: None });
                }
                b'b' => {
                    let new_state = self.pop()?;
                    let target = self.top()?;
                    match &mut self.values.0[target] {
                        Value::Object { state, .. } => *state = Some(new_state),
                        // cloudpickle fills in classes and functions this way; inert here.
                        Value::Global { .. } => {}
                        _ => return Err(self.malformed("BUILD on a value that is not an object".into())),
                    }
                }
                b']' => self.push(Value::List(Vec::new())),
                b'a' => {
                    let item = self.pop()?;
                    self.list_extend(vec![item])?;
                }
                b'e' => {
                    let items = self.pop_mark()?;
                    self.list_extend(items)?;
                }
                b'}' => self.push(Value::Dict(Vec::new())),
                b's' => {
                    let value = self.pop()?;
                    let key = self.pop()?;
                    self.dict_extend(vec![(key, value)])?;
                }
                b'u' => {
                    let items = self.pop_mark()?;
                    if items.len() % 2 != 0 {
                        return Err(self.malformed("SETITEMS with an odd number of items".into()));
                    }
                    let pairs = items.chunks_exact(2).map(|kv| (kv[0], kv[1])).collect();
                    self.dict_extend(pairs)?;
                }
                b'.' => {
                    let root = self.pop()?;
                    return Ok((self.values, root));
                }
                _ => return Err(PickleError::UnsupportedOpcode { opcode: op, offset: self.offset }),
            }
        }
    }

    fn malformed(&self, reason: String) -> PickleError {
        PickleError::Malformed { opcode: self.opcode, offset: self.offset, reason }
    }

    /// The next `len` bytes of the opcode's argument.
    fn take(&mut self, len: usize) -> Result<&'a [u8], PickleError> {
        let data: &'a [u8] = self.data;
        let bytes = self
            .pos
            .checked_add(len)
            .and_then(|end| data.get(self.pos..end))
            .ok_or(PickleError::Truncated { opcode: self.opcode, offset: self.offset })?;
        self.pos += len;
        Ok(bytes)
    }

    fn array<const N: usize>(&mut self) -> Result<[u8; N], PickleError> {
        let bytes = self.take(N)?;
        let mut out = [0; N];
        out.copy_from_slice(bytes);
        Ok(out)
    }

    fn u32(&mut self) -> Result<u32, PickleError> {
        Ok(u32::from_le_bytes(self.array()?))
    }

    /// A 4-byte length prefix.
    fn len32(&mut self) -> Result<usize, PickleError> {
        let len = self.u32()?;
        usize::try_from(len).map_err(|_| self.malformed(format!("length {len} does not fit in memory")))
    }

    fn utf8(&mut self, len: usize) -> Result<&'a str, PickleError> {
        let bytes = self.take(len)?;
        std::str::from_utf8(bytes).map_err(|e| self.malformed(format!("string is not UTF-8: {e}")))
    }

    /// A newline-terminated text argument (GLOBAL's module and name).
    fn line(&mut self) -> Result<&'a str, PickleError> {
        let rest = self.data.get(self.pos..).unwrap_or_default();
        let len = rest
            .iter()
            .position(|&b| b == b'\n')
            .ok_or(PickleError::Truncated { opcode: self.opcode, offset: self.offset })?;
        let line = self.utf8(len)?;
        self.pos += 1;
        Ok(line)
    }

    fn push(&mut self, value: Value<'a>) {
        self.stack.push(self.values.0.len());
        self.values.0.push(value);
    }

    /// The stack position below which the current MARK protects values.
    fn fence(&self) -> usize {
        self.marks.last().copied().unwrap_or(0)
    }

    fn top(&self) -> Result<Id, PickleError> {
        match self.stack.last() {
            Some(&id) if self.stack.len() > self.fence() => Ok(id),
            _ => Err(self.malformed("stack underflow".into())),
        }
    }

    fn pop(&mut self) -> Result<Id, PickleError> {
        let id = self.top()?;
        self.stack.pop();
        Ok(id)
    }

    fn pop_n(&mut self, n: usize) -> Result<Vec<Id>, PickleError> {
        let start = self
            .stack
            .len()
            .checked_sub(n)
            .filter(|&start| start >= self.fence())
            .ok_or_else(|| self.malformed("stack underflow".into()))?;
        Ok(self.stack.split_off(start))
    }

    /// Pops everything above the innermost MARK, and the MARK.
    fn pop_mark(&mut self) -> Result<Vec<Id>, PickleError> {
        let start = self.marks.pop().ok_or_else(|| self.malformed("no MARK to pop to".into()))?;
        Ok(self.stack.split_off(start))
    }

    fn memo_put(&mut self, index: u32) -> Result<(), PickleError> {
        let id = self.top()?;
        self.memo.insert(index, id);
        Ok(())
    }

    fn memo_get(&mut self, index: u32) -> Result<(), PickleError> {
        let id =
            *self.memo.get(&index).ok_or_else(|| self.malformed(format!("memo entry {index} was never stored")))?;
        self.stack.push(id);
        Ok(())
    }

    fn list_extend(&mut self, items: Vec<Id>) -> Result<(), PickleError> {
        let target = self.top()?;
        match &mut self.values.0[target] {
            Value::List(list) => list.extend(items),
            // A list subclass built by a call: its items would go to its
            // `append`, which is never run; nothing here reads them.
            Value::Object { .. } => {}
            _ => return Err(self.malformed("append to a value that is not a list".into())),
        }
        Ok(())
    }

    fn dict_extend(&mut self, pairs: Vec<(Id, Id)>) -> Result<(), PickleError> {
        let target = self.top()?;
        match &mut self.values.0[target] {
            Value::Dict(dict) => dict.extend(pairs),
            // A dict subclass built by a call (`__setitem__`, never run).
            Value::Object { .. } => {}
            _ => return Err(self.malformed("set item on a value that is not a dict".into())),
        }
        Ok(())
    }
}

/// The value of a `LONG1` argument, if it fits in an `i64`.
fn long_value(digits: &[u8]) -> Option<i64> {
    if digits.len() > 8 {
        return None;
    }
    let negative = digits.last().is_some_and(|&b| b & 0x80 != 0);
    let mut buf = [if negative { 0xff } else { 0 }; 8];
    buf[..digits.len()].copy_from_slice(digits);
    Some(i64::from_le_bytes(buf))
}

fn opcode_name(op: u8) -> &'static str {
    match op {
        0x80 => "PROTO",
        0x95 => "FRAME",
        b'c' => "GLOBAL",
        0x93 => "STACK_GLOBAL",
        0x94 => "MEMOIZE",
        b'0' => "POP",
        b'G' => "BINFLOAT",
        0x81 => "NEWOBJ",
        b'q' => "BINPUT",
        b'r' => "LONG_BINPUT",
        b'h' => "BINGET",
        b'j' => "LONG_BINGET",
        b'(' => "MARK",
        b't' => "TUPLE",
        b')' => "EMPTY_TUPLE",
        0x85 => "TUPLE1",
        0x86 => "TUPLE2",
        0x87 => "TUPLE3",
        b'J' => "BININT",
        b'K' => "BININT1",
        b'M' => "BININT2",
        0x8a => "LONG1",
        b'C' => "SHORT_BINBYTES",
        b'B' => "BINBYTES",
        0x8c => "SHORT_BINUNICODE",
        b'X' => "BINUNICODE",
        0x88 => "NEWTRUE",
        0x89 => "NEWFALSE",
        b'N' => "NONE",
        b'R' => "REDUCE",
        b'b' => "BUILD",
        b']' => "EMPTY_LIST",
        b'a' => "APPEND",
        b'e' => "APPENDS",
        b'}' => "EMPTY_DICT",
        b's' => "SETITEM",
        b'u' => "SETITEMS",
        b'.' => "STOP",
        _ => "unknown",
    }
}

impl<'a> Values<'a> {
    /// Describes a value for error messages.
    fn describe(&self, id: Id) -> String {
        match &self.0[id] {
            Value::None => "None".into(),
            Value::Bool(b) => format!("bool {b}"),
            Value::Int(i) => format!("int {i}"),
            Value::Float(x) => format!("float {x}"),
            Value::Bytes(b) => format!("{} bytes", b.len()),
            Value::Str(s) => format!("string {s:?}"),
            Value::Tuple(items) => format!("a {}-tuple", items.len()),
            Value::List(_) => "a list".into(),
            Value::Dict(_) => "a dict".into(),
            Value::Global { module, name } => format!("{module}.{name}"),
            Value::Object { callable, .. } => match &self.0[*callable] {
                Value::Global { module, name } => format!("a call of {module}.{name}"),
                _ => "a call of a computed callable".into(),
            },
        }
    }

    fn is_global(&self, id: Id, expected: &[(&str, &str)]) -> bool {
        matches!(&self.0[id], Value::Global { module, name } if expected.contains(&(*module, *name)))
    }

    fn tuple(&self, id: Id, what: &str) -> Result<&[Id], PickleError> {
        match &self.0[id] {
            Value::Tuple(items) => Ok(items),
            _ => Err(PickleError::NotAnArray(format!("{what} is {}, not a tuple", self.describe(id)))),
        }
    }

    fn str(&self, id: Id, what: &str) -> Result<&'a str, PickleError> {
        match self.0[id] {
            Value::Str(s) => Ok(s),
            _ => Err(PickleError::NotAnArray(format!("{what} is {}, not a string", self.describe(id)))),
        }
    }

    /// The arguments and `BUILD` state of a call of one of `callables`.
    fn call(&self, id: Id, callables: &[(&str, &str)], what: &str) -> Result<(&[Id], &[Id]), PickleError> {
        let wrong = || {
            let expected: Vec<String> = callables.iter().map(|(m, n)| format!("{m}.{n}")).collect();
            PickleError::NotAnArray(format!(
                "{what} is {}, expected a call of {}",
                self.describe(id),
                expected.join(" or ")
            ))
        };
        match self.0[id] {
            Value::Object { callable, args, state } if self.is_global(callable, callables) => {
                let state = state.ok_or_else(|| PickleError::NotAnArray(format!("{what} has no BUILD state")))?;
                Ok((
                    self.tuple(args, &format!("the arguments of {what}"))?,
                    self.tuple(state, &format!("the state of {what}"))?,
                ))
            }
            _ => Err(wrong()),
        }
    }

    /// Reads the 1-D float32 array `numpy.core.multiarray._reconstruct` built at `root`.
    fn f32_array(&self, root: Id) -> Result<Vec<f32>, PickleError> {
        let array = self.ndarray(root)?;
        if array.shape.len() != 1 {
            return Err(PickleError::NotAnArray(format!("the array has {} dimensions, expected 1", array.shape.len())));
        }
        if !array.float32 {
            return Err(PickleError::UnsupportedDtype("<f8 (expected '<f4')".into()));
        }
        Ok(array.to_f32())
    }

    /// Reads a numpy array or numpy scalar of dtype `<f4` or `<f8` at `id`.
    fn ndarray(&self, id: Id) -> Result<NdArray, PickleError> {
        const SCALAR: &[(&str, &str)] = &[("numpy.core.multiarray", "scalar"), ("numpy._core.multiarray", "scalar")];
        if let Value::Object { callable, args, .. } = self.0[id]
            && self.is_global(callable, SCALAR)
        {
            // numpy.core.multiarray.scalar(dtype, raw bytes of one element).
            let args = self.tuple(args, "the arguments of numpy's scalar")?;
            let &[dtype, data] = args else {
                return Err(PickleError::NotAnArray(format!(
                    "numpy's scalar takes {} arguments, expected 2",
                    args.len()
                )));
            };
            return self.elements(Vec::new(), dtype, data);
        }
        const RECONSTRUCT: &[(&str, &str)] =
            &[("numpy.core.multiarray", "_reconstruct"), ("numpy._core.multiarray", "_reconstruct")];
        let (args, state) = self.call(id, RECONSTRUCT, "the pickled object")?;
        if !args.first().is_some_and(|&cls| self.is_global(cls, &[("numpy", "ndarray")])) {
            return Err(PickleError::NotAnArray("_reconstruct is not given numpy.ndarray".into()));
        }
        // ndarray.__setstate__ takes (version, shape, dtype, fortran, data)
        // or, from old pickles, the same without the version.
        let fields = match state.len() {
            5 => &state[1..],
            4 => state,
            n => return Err(PickleError::NotAnArray(format!("the array state is a {n}-tuple, expected 4 or 5 items"))),
        };
        let [shape, dtype, fortran, data] = [fields[0], fields[1], fields[2], fields[3]];
        let mut dims = Vec::new();
        for &n in self.tuple(shape, "the array shape")? {
            match self.0[n] {
                Value::Int(n) if n >= 0 => dims.push(
                    usize::try_from(n)
                        .map_err(|_| PickleError::NotAnArray(format!("the array dimension {n} is too large")))?,
                ),
                _ => return Err(PickleError::NotAnArray(format!("an array dimension is {}", self.describe(n)))),
            }
        }
        // Up to one dimension larger than 1, C and Fortran order coincide.
        let fortran = matches!(self.0[fortran], Value::Bool(true) | Value::Int(1));
        if fortran && dims.iter().filter(|&&d| d > 1).count() > 1 {
            return Err(PickleError::NotAnArray(format!("the {dims:?} array is in Fortran order; expected C order")));
        }
        self.elements(dims, dtype, data)
    }

    /// The elements of an array of shape `dims` from its dtype and raw bytes.
    fn elements(&self, dims: Vec<usize>, dtype: Id, data: Id) -> Result<NdArray, PickleError> {
        let width = self.dtype_width(dtype)?;
        let Value::Bytes(raw) = self.0[data] else {
            return Err(PickleError::NotAnArray(format!("the array data is {}, not bytes", self.describe(data))));
        };
        let elements = dims.iter().try_fold(1u64, |n, &d| n.checked_mul(d as u64)).unwrap_or(u64::MAX);
        let expected = elements.saturating_mul(width as u64);
        if u64::try_from(raw.len()).ok() != Some(expected) {
            return Err(PickleError::LengthMismatch { elements, expected, actual: raw.len() });
        }
        let data = if width == 4 {
            raw.chunks_exact(4).map(|b| f64::from(f32::from_le_bytes([b[0], b[1], b[2], b[3]]))).collect()
        } else {
            raw.chunks_exact(8).map(|b| f64::from_le_bytes(b.try_into().expect("chunks of 8"))).collect()
        };
        Ok(NdArray { shape: dims, data, float32: width == 4 })
    }

    /// The element width of `numpy.dtype('f4')` or `numpy.dtype('f8')` with byte order `<`.
    fn dtype_width(&self, id: Id) -> Result<usize, PickleError> {
        let (args, state) = self.call(id, &[("numpy", "dtype")], "the array dtype")?;
        let descr = match args.first() {
            Some(&d) => self.str(d, "the dtype name")?,
            None => return Err(PickleError::NotAnArray("numpy.dtype is called without arguments".into())),
        };
        // dtype state: (version, byteorder, subarray, names, fields, ...).
        let order = match state.get(1) {
            Some(&o) => self.str(o, "the dtype byte order")?,
            None => return Err(PickleError::NotAnArray("the dtype state has no byte order".into())),
        };
        match (descr, order) {
            ("f4", "<") => Ok(4),
            ("f8", "<") => Ok(8),
            _ => Err(PickleError::UnsupportedDtype(format!("{order}{descr}"))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `pickle.dumps(numpy.array(values, '<f4'), protocol=3)` as numpy writes
    /// it: the opcode sequence of the zoo files.
    fn numpy_pickle(values: &[f32]) -> Vec<u8> {
        let mut p = b"\x80\x03cnumpy.core.multiarray\n_reconstruct\nq\x00cnumpy\nndarray\nq\x01K\x00\x85q\x02C\x01bq\x03\x87q\x04Rq\x05(K\x01".to_vec();
        p.push(b'J');
        p.extend((values.len() as i32).to_le_bytes());
        p.extend(b"\x85q\x06cnumpy\ndtype\nq\x07X\x02\x00\x00\x00f4q\x08K\x00K\x01\x87q\tRq\n(K\x03X\x01\x00\x00\x00<q\x0bNNNJ\xff\xff\xff\xffJ\xff\xff\xff\xffK\x00tq\x0cb\x89B");
        p.extend((values.len() as u32 * 4).to_le_bytes());
        for v in values {
            p.extend(v.to_le_bytes());
        }
        p.extend(b"q\rtq\x0eb.");
        p
    }

    #[test]
    fn reads_a_numpy_array() {
        let values = [1.5f32, -2.0, 0.0, f32::MAX];
        assert_eq!(load_f32_array(&numpy_pickle(&values)), Ok(values.to_vec()));
        assert_eq!(load_f32_array(&numpy_pickle(&[])), Ok(vec![]));
    }

    #[test]
    fn every_truncation_is_an_error() {
        let p = numpy_pickle(&[1.0, 2.0, 3.0]);
        for cut in 0..p.len() {
            assert!(load_f32_array(&p[..cut]).is_err(), "cut at {cut} parsed");
        }
    }

    #[test]
    fn wrong_length_or_dtype_is_reported() {
        let mut p = numpy_pickle(&[1.0, 2.0]);
        // Claim three elements while holding data for two.
        let at = p.windows(5).position(|w| w == b"J\x02\x00\x00\x00").unwrap();
        p[at + 1] = 3;
        assert_eq!(load_f32_array(&p), Err(PickleError::LengthMismatch { elements: 3, expected: 12, actual: 8 }));

        let mut p = numpy_pickle(&[1.0]);
        let at = p.windows(5).position(|w| w == b"\x01\x00\x00\x00<").unwrap();
        p[at + 4] = b'>';
        assert_eq!(load_f32_array(&p), Err(PickleError::UnsupportedDtype(">f4".into())));
    }

    #[test]
    fn other_pickles_are_rejected() {
        // pickle.dumps((1, 2), protocol=2): not an array.
        assert!(matches!(load_f32_array(b"\x80\x02K\x01K\x02\x86q\x00."), Err(PickleError::NotAnArray(_))));
        // An unsupported opcode (protocol 0's text INT).
        assert_eq!(load_f32_array(b"\x80\x02I1\n."), Err(PickleError::UnsupportedOpcode { opcode: b'I', offset: 2 }));
        // Popping below a MARK.
        assert!(matches!(load_f32_array(b"K\x01(R."), Err(PickleError::Malformed { .. })));
        // BINGET of a memo entry never stored.
        assert!(matches!(load_f32_array(b"h\x07."), Err(PickleError::Malformed { .. })));
    }

    #[test]
    fn machine_handles_lists_dicts_and_memo() {
        // [1, 2, 3] built with APPEND/APPENDS, then {1: True} and a memo copy.
        let p = b"]q\x00K\x01a(K\x02K\x03e}(K\x01\x88uh\x00\x86.";
        let (values, root) = Machine::new(p).run().unwrap();
        let items = values.tuple(root, "root").unwrap();
        assert_eq!(items.len(), 2);
        assert!(matches!(&values.0[items[0]], Value::Dict(d) if d.len() == 1));
        assert!(matches!(&values.0[items[1]], Value::List(l) if l.len() == 3));
        // POP drops the top; BINFLOAT is big-endian; MEMOIZE stores in the next slot.
        let p = b"K\x01K\x020G\x3f\xf8\x00\x00\x00\x00\x00\x00\x94h\x00\x87.";
        let pickle = Pickle::parse(p).unwrap();
        let items: Vec<f64> = pickle.root().items().unwrap().iter().map(|n| n.number().unwrap()).collect();
        assert_eq!(items, [1.0, 1.5, 1.5]);
        assert_eq!(long_value(&[0xff]), Some(-1));
        assert_eq!(long_value(&[0x00, 0x01]), Some(256));
        assert_eq!(long_value(&[0; 9]), None);
    }
}
