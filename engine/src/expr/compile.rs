//! Compiled expressions: a flat list of stack-machine operations, built into a tree of
//! closures for evaluation (`closure.rs`), so that an evaluation never allocates and
//! dispatches no operation; the operations stay for tracing a non-finite value to its
//! place in the text, and for dependency analysis.
//!
//! Constant subexpressions are folded at compile time with the same scalar functions the
//! evaluation uses, so a folded value is bit-identical to evaluating it at run time. The
//! commonest shapes (`x + 2`, `a*b`, `x^2`) become one fused operation instead of two or
//! three.

use super::closure::{self, Node};
use super::{apply_binary, apply_func1, apply_unary, BinaryOp, Expr, ExprError, ExprKind, Func, UnaryOp};
use crate::error::ModelErrorKind;

/// Depth of the evaluation stack; deeper expressions are refused at compile time.
pub const STACK_SIZE: usize = 64;

/// Where a name's value comes from when a compiled expression is evaluated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Slot {
    /// `banks[bank][index]` of [`CompiledExpr::eval`].
    Var {
        /// Which slice of `banks` (the caller's convention, e.g. states, inputs, locals).
        bank: u8,
        /// Position in that slice; out of range reads NaN.
        index: u32,
    },
    /// A value fixed at compile time (a model parameter, SI); folded like a literal.
    Const(f64),
    /// The simulation time `t` passed to [`CompiledExpr::eval`], s.
    Time,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Op {
    Const(f64),
    Load(u8, u32),
    Time,
    Neg,
    Not,
    Func(Func),
    Add,
    Sub,
    Mul,
    Div,
    Pow,
    Lt,
    Le,
    Gt,
    Ge,
    Eq,
    Ne,
    And,
    Or,
    Atan2,
    Min,
    Max,
    /// Pops `else`, `then`, `cond`.
    If,
    // Fused forms whose right operand is a constant or a variable.
    AddC(f64),
    SubC(f64),
    MulC(f64),
    DivC(f64),
    AddV(u8, u32),
    SubV(u8, u32),
    MulV(u8, u32),
    DivV(u8, u32),
    Square,
    Powi(i32),
}

impl Op {
    /// Net change of the stack depth.
    fn effect(self) -> i32 {
        match self {
            Op::Const(_) | Op::Load(..) | Op::Time => 1,
            Op::Add
            | Op::Sub
            | Op::Mul
            | Op::Div
            | Op::Pow
            | Op::Lt
            | Op::Le
            | Op::Gt
            | Op::Ge
            | Op::Eq
            | Op::Ne
            | Op::And
            | Op::Or
            | Op::Atan2
            | Op::Min
            | Op::Max => -1,
            Op::If => -2,
            _ => 0,
        }
    }

    fn binary(op: BinaryOp) -> Op {
        match op {
            BinaryOp::Add => Op::Add,
            BinaryOp::Sub => Op::Sub,
            BinaryOp::Mul => Op::Mul,
            BinaryOp::Div => Op::Div,
            BinaryOp::Pow => Op::Pow,
            BinaryOp::Lt => Op::Lt,
            BinaryOp::Le => Op::Le,
            BinaryOp::Gt => Op::Gt,
            BinaryOp::Ge => Op::Ge,
            BinaryOp::Eq => Op::Eq,
            BinaryOp::Ne => Op::Ne,
            BinaryOp::And => Op::And,
            BinaryOp::Or => Op::Or,
        }
    }
}

/// An expression compiled for fast repeated evaluation.
#[derive(Debug, Clone)]
pub struct CompiledExpr {
    /// What [`CompiledExpr::eval`] runs: the operations as a tree of closures.
    root: Node,
    ops: Vec<Op>,
    /// For each operation, the byte range of the subexpression it computes, so that a
    /// non-finite result can be traced to the place in the text that produced it.
    spans: Vec<(u32, u32)>,
}

/// Why an evaluation gave a non-finite value: the operation that first made it (from
/// finite operands), and the byte range of its subexpression in the expression text.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NonFinite {
    /// What kind of operation made it.
    pub cause: NonFiniteCause,
    /// Byte offset where that operation's subexpression starts in the expression text.
    pub start: usize,
    /// Byte offset one past its end.
    pub end: usize,
    /// The non-finite result of that operation.
    pub value: f64,
}

/// The kind of operation that first turned finite operands into a NaN or an infinity;
/// `Display` gives a phrase for messages ("division by zero").
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NonFiniteCause {
    /// A finite, nonzero number divided by zero (`0/0` is [`NonFiniteCause::Invalid`]).
    DivisionByZero,
    /// `ln(0)` or `log10(0)`.
    LogOfZero,
    /// `0/0`, or a function outside its domain (`sqrt(-1)`, `ln(-1)`, `asin(2)`).
    Invalid,
    /// A finite result too large for a float (`exp(1000)`, `10^400`).
    Overflow,
    /// A value read by the expression (an input or state) is itself not finite.
    NonFiniteValue,
    /// The constant `inf`.
    Infinity,
}

impl std::fmt::Display for NonFiniteCause {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            NonFiniteCause::DivisionByZero => "division by zero",
            NonFiniteCause::LogOfZero => "logarithm of zero",
            NonFiniteCause::Invalid => "invalid operation (0/0, or a function outside its domain)",
            NonFiniteCause::Overflow => "overflow",
            NonFiniteCause::NonFiniteValue => "a value it reads is not finite",
            NonFiniteCause::Infinity => "the constant `inf`",
        })
    }
}

/// Compile `expr`, resolving each name with `resolve` (`pi` and `inf` are built in; the
/// caller resolves `time` to [`Slot::Time`] if it wants it). A name it can't resolve is
/// an "unknown variable" error at the name.
pub fn compile(expr: &Expr, resolve: &dyn Fn(&str) -> Option<Slot>) -> Result<CompiledExpr, ExprError> {
    let mut c = Compiler { ops: Vec::new(), spans: Vec::new(), resolve };
    c.emit(expr)?;
    let mut depth = 0i32;
    let mut max = 0i32;
    for op in &c.ops {
        depth += op.effect();
        max = max.max(depth);
    }
    if max as usize > STACK_SIZE {
        return Err(ExprError::new(
            ModelErrorKind::BadExpression,
            expr.start,
            expr.end - expr.start,
            format!("expression too deeply nested (it needs {max} stack entries, at most {STACK_SIZE} are available)"),
        )
        .with_help("split it into intermediate equations"));
    }
    let root = closure::build(&c.ops).ok_or_else(|| {
        ExprError::new(ModelErrorKind::BadExpression, expr.start, expr.end - expr.start, "internal: malformed code")
    })?;
    Ok(CompiledExpr { root, ops: c.ops, spans: c.spans })
}

struct Compiler<'a> {
    ops: Vec<Op>,
    /// Parallel to `ops`.
    spans: Vec<(u32, u32)>,
    resolve: &'a dyn Fn(&str) -> Option<Slot>,
}

impl Compiler<'_> {
    /// The value of the code from `from` on, if it is a single constant.
    fn constant_from(&self, from: usize) -> Option<f64> {
        match self.ops[from..] {
            [Op::Const(c)] => Some(c),
            _ => None,
        }
    }

    /// The values of two operands whose code starts at `s` and `m`, if both are constants.
    fn constants(&self, s: usize, m: usize) -> Option<(f64, f64)> {
        match self.ops[s..] {
            [Op::Const(x), Op::Const(y)] if m == s + 1 => Some((x, y)),
            _ => None,
        }
    }

    fn push(&mut self, op: Op, e: &Expr) {
        self.ops.push(op);
        self.spans.push((e.start as u32, e.end as u32));
    }

    fn truncate(&mut self, len: usize) {
        self.ops.truncate(len);
        self.spans.truncate(len);
    }

    fn replace_with_const(&mut self, from: usize, v: f64, e: &Expr) {
        self.truncate(from);
        self.push(Op::Const(v), e);
    }

    fn emit(&mut self, e: &Expr) -> Result<(), ExprError> {
        match &e.kind {
            ExprKind::Num(v) => self.push(Op::Const(*v), e),
            ExprKind::Quantity { value, .. } => self.push(Op::Const(*value), e),
            ExprKind::Const(c) => self.push(Op::Const(c.value()), e),
            ExprKind::Var(name) => {
                let op = match (self.resolve)(name) {
                    Some(Slot::Var { bank, index }) => Op::Load(bank, index),
                    Some(Slot::Const(c)) => Op::Const(c),
                    Some(Slot::Time) => Op::Time,
                    None => return Err(unknown_variable(e, name)),
                };
                self.push(op, e);
            }
            ExprKind::Unary(op, a) => {
                let s = self.ops.len();
                self.emit(a)?;
                match self.constant_from(s) {
                    Some(c) => self.replace_with_const(s, apply_unary(*op, c), e),
                    None => self.push(if *op == UnaryOp::Neg { Op::Neg } else { Op::Not }, e),
                }
            }
            ExprKind::Binary(op, a, b) => {
                let s = self.ops.len();
                self.emit(a)?;
                let m = self.ops.len();
                self.emit(b)?;
                self.finish_binary(s, m, *op, e);
            }
            ExprKind::Call(Func::If, args) => {
                let s = self.ops.len();
                self.emit(&args[0])?;
                if let Some(c) = self.constant_from(s) {
                    self.truncate(s);
                    return self.emit(if c != 0.0 { &args[1] } else { &args[2] });
                }
                self.emit(&args[1])?;
                self.emit(&args[2])?;
                self.push(Op::If, e);
            }
            ExprKind::Call(f @ (Func::Min | Func::Max | Func::Atan2), args) => {
                let s = self.ops.len();
                self.emit(&args[0])?;
                for a in &args[1..] {
                    let m = self.ops.len();
                    self.emit(a)?;
                    match self.constants(s, m) {
                        Some((x, y)) => self.replace_with_const(s, fold2(*f, x, y), e),
                        None => self.push(
                            match f {
                                Func::Min => Op::Min,
                                Func::Max => Op::Max,
                                _ => Op::Atan2,
                            },
                            e,
                        ),
                    }
                }
            }
            ExprKind::Call(f, args) => {
                let s = self.ops.len();
                self.emit(&args[0])?;
                match self.constant_from(s) {
                    Some(c) => self.replace_with_const(s, apply_func1(*f, c), e),
                    None => self.push(Op::Func(*f), e),
                }
            }
        }
        Ok(())
    }

    /// Left operand's code starts at `s`, right operand's at `m`.
    fn finish_binary(&mut self, s: usize, m: usize, op: BinaryOp, e: &Expr) {
        if let Some((x, y)) = self.constants(s, m) {
            return self.replace_with_const(s, apply_binary(op, x, y), e);
        }
        let fused = match (op, &self.ops[m..]) {
            (BinaryOp::Add, [Op::Const(c)]) => Some(Op::AddC(*c)),
            (BinaryOp::Sub, [Op::Const(c)]) => Some(Op::SubC(*c)),
            (BinaryOp::Mul, [Op::Const(c)]) => Some(Op::MulC(*c)),
            (BinaryOp::Div, [Op::Const(c)]) => Some(Op::DivC(*c)),
            (BinaryOp::Pow, [Op::Const(c)]) if *c == 2.0 => Some(Op::Square),
            (BinaryOp::Pow, [Op::Const(c)]) if c.fract() == 0.0 && c.abs() <= 64.0 => Some(Op::Powi(*c as i32)),
            (BinaryOp::Add, [Op::Load(b, i)]) => Some(Op::AddV(*b, *i)),
            (BinaryOp::Sub, [Op::Load(b, i)]) => Some(Op::SubV(*b, *i)),
            (BinaryOp::Mul, [Op::Load(b, i)]) => Some(Op::MulV(*b, *i)),
            (BinaryOp::Div, [Op::Load(b, i)]) => Some(Op::DivV(*b, *i)),
            _ => None,
        };
        match fused {
            Some(f) => {
                self.truncate(m);
                self.push(f, e);
            }
            None => self.push(Op::binary(op), e),
        }
    }
}

#[cold]
#[inline(never)]
fn unknown_variable(e: &Expr, name: &str) -> ExprError {
    ExprError::new(ModelErrorKind::BadExpression, e.start, e.end - e.start, format!("unknown variable `{name}`"))
}

fn fold2(f: Func, x: f64, y: f64) -> f64 {
    match f {
        Func::Min => x.min(y),
        Func::Max => x.max(y),
        _ => x.atan2(y),
    }
}

#[inline(always)]
pub(super) fn load(banks: &[&[f64]], bank: u8, index: u32) -> f64 {
    // A slot outside the banks is the caller's bug; NaN makes it visible without
    // a panic in the middle of a run.
    match banks.get(bank as usize) {
        Some(b) => b.get(index as usize).copied().unwrap_or(f64::NAN),
        None => f64::NAN,
    }
}

impl CompiledExpr {
    /// Evaluate at time `t`; `banks[bank][index]` holds the value of a [`Slot::Var`].
    /// Booleans are 1.0 and 0.0; both branches of an `if` are evaluated.
    #[inline]
    pub fn eval(&self, t: f64, banks: &[&[f64]]) -> f64 {
        self.root.eval(t, banks)
    }

    /// The same value by the stack machine, operation by operation: the reference the
    /// closures are tested against.
    #[cfg(test)]
    pub(crate) fn eval_stack(&self, t: f64, banks: &[&[f64]]) -> f64 {
        let mut st = [0.0f64; STACK_SIZE];
        // `top` is the index of the top entry; the first push moves it to 0.
        let mut top = usize::MAX;
        macro_rules! push {
            ($v:expr) => {{
                let v = $v;
                top = top.wrapping_add(1);
                st[top] = v;
            }};
        }
        macro_rules! bin {
            (|$a:ident, $b:ident| $body:expr) => {{
                let $b = st[top];
                top -= 1;
                let $a = st[top];
                st[top] = $body;
            }};
        }
        macro_rules! un {
            (|$a:ident| $body:expr) => {{
                let $a = st[top];
                st[top] = $body;
            }};
        }
        for &op in &self.ops {
            match op {
                Op::Const(c) => push!(c),
                Op::Load(b, i) => push!(load(banks, b, i)),
                Op::Time => push!(t),
                Op::Neg => un!(|a| -a),
                Op::Not => un!(|a| apply_unary(UnaryOp::Not, a)),
                Op::Func(f) => un!(|a| apply_func1(f, a)),
                Op::Add => bin!(|a, b| a + b),
                Op::Sub => bin!(|a, b| a - b),
                Op::Mul => bin!(|a, b| a * b),
                Op::Div => bin!(|a, b| a / b),
                Op::Pow => bin!(|a, b| a.powf(b)),
                Op::Lt => bin!(|a, b| apply_binary(BinaryOp::Lt, a, b)),
                Op::Le => bin!(|a, b| apply_binary(BinaryOp::Le, a, b)),
                Op::Gt => bin!(|a, b| apply_binary(BinaryOp::Gt, a, b)),
                Op::Ge => bin!(|a, b| apply_binary(BinaryOp::Ge, a, b)),
                Op::Eq => bin!(|a, b| apply_binary(BinaryOp::Eq, a, b)),
                Op::Ne => bin!(|a, b| apply_binary(BinaryOp::Ne, a, b)),
                Op::And => bin!(|a, b| apply_binary(BinaryOp::And, a, b)),
                Op::Or => bin!(|a, b| apply_binary(BinaryOp::Or, a, b)),
                Op::Atan2 => bin!(|a, b| a.atan2(b)),
                Op::Min => bin!(|a, b| a.min(b)),
                Op::Max => bin!(|a, b| a.max(b)),
                Op::If => {
                    let e = st[top];
                    let th = st[top - 1];
                    top -= 2;
                    st[top] = if st[top] != 0.0 { th } else { e };
                }
                Op::AddC(c) => un!(|a| a + c),
                Op::SubC(c) => un!(|a| a - c),
                Op::MulC(c) => un!(|a| a * c),
                Op::DivC(c) => un!(|a| a / c),
                Op::AddV(b, i) => un!(|a| a + load(banks, b, i)),
                Op::SubV(b, i) => un!(|a| a - load(banks, b, i)),
                Op::MulV(b, i) => un!(|a| a * load(banks, b, i)),
                Op::DivV(b, i) => un!(|a| a / load(banks, b, i)),
                Op::Square => un!(|a| a * a),
                Op::Powi(n) => un!(|a| a.powi(n)),
            }
        }
        st[0]
    }

    /// Why the value at `t` is not finite, if it is not: the operation that made a
    /// non-finite value out of finite operands, and whose value reached the result, at its
    /// place in the expression text.
    ///
    /// A second, checking pass of the same operations, so that [`CompiledExpr::eval`]
    /// pays nothing for it: it is meant for the moment a non-finite value has appeared,
    /// which is rare and ends the run. It does not allocate either.
    pub fn explain_non_finite(&self, t: f64, banks: &[&[f64]]) -> Option<NonFinite> {
        let mut st = [0.0f64; STACK_SIZE];
        // For each non-finite stack entry, the operation it came from: both branches of
        // an `if` are evaluated, so only what reaches the result is the cause.
        let mut origin: [Option<NonFinite>; STACK_SIZE] = [None; STACK_SIZE];
        let mut top = usize::MAX;
        for (k, &op) in self.ops.iter().enumerate() {
            // The operands this operation reads, in order (a fused variable is the second).
            let mut args = [0.0f64; 3];
            let n_args = match op {
                Op::Const(_) | Op::Load(..) | Op::Time => 0,
                Op::If => 3,
                _ if op.effect() == -1 => 2,
                _ => 1,
            };
            let mut origins = [None; 3];
            for (i, (a, o)) in args[..n_args].iter_mut().zip(&mut origins).enumerate() {
                *a = st[top + 1 + i - n_args];
                *o = origin[top + 1 + i - n_args];
            }
            top = top.wrapping_add(1).wrapping_sub(n_args);
            let (a, b) = (args[0], args[1]);
            let (result, divisor) = match op {
                Op::Const(c) => (c, None),
                Op::Load(bk, i) => (load(banks, bk, i), None),
                Op::Time => (t, None),
                Op::Neg => (-a, None),
                Op::Not => (apply_unary(UnaryOp::Not, a), None),
                Op::Func(f) => (apply_func1(f, a), None),
                Op::Add => (a + b, None),
                Op::Sub => (a - b, None),
                Op::Mul => (a * b, None),
                Op::Div => (a / b, Some(b)),
                Op::Pow => (a.powf(b), None),
                Op::Lt => (apply_binary(BinaryOp::Lt, a, b), None),
                Op::Le => (apply_binary(BinaryOp::Le, a, b), None),
                Op::Gt => (apply_binary(BinaryOp::Gt, a, b), None),
                Op::Ge => (apply_binary(BinaryOp::Ge, a, b), None),
                Op::Eq => (apply_binary(BinaryOp::Eq, a, b), None),
                Op::Ne => (apply_binary(BinaryOp::Ne, a, b), None),
                Op::And => (apply_binary(BinaryOp::And, a, b), None),
                Op::Or => (apply_binary(BinaryOp::Or, a, b), None),
                Op::Atan2 => (a.atan2(b), None),
                Op::Min => (a.min(b), None),
                Op::Max => (a.max(b), None),
                Op::If => (if a != 0.0 { args[1] } else { args[2] }, None),
                Op::AddC(c) => (a + c, None),
                Op::SubC(c) => (a - c, None),
                Op::MulC(c) => (a * c, None),
                Op::DivC(c) => (a / c, Some(c)),
                Op::AddV(bk, i) => (a + load(banks, bk, i), None),
                Op::SubV(bk, i) => (a - load(banks, bk, i), None),
                Op::MulV(bk, i) => (a * load(banks, bk, i), None),
                Op::DivV(bk, i) => {
                    let v = load(banks, bk, i);
                    (a / v, Some(v))
                }
                Op::Square => (a * a, None),
                Op::Powi(n) => (a.powi(n), None),
            };
            st[top] = result;
            origin[top] = None;
            if result.is_finite() {
                continue;
            }
            if op == Op::If {
                origin[top] = if a != 0.0 { origins[1] } else { origins[2] };
                continue;
            }
            let read = match op {
                Op::AddV(bk, i) | Op::SubV(bk, i) | Op::MulV(bk, i) | Op::DivV(bk, i) => load(banks, bk, i),
                _ => 0.0,
            };
            if args[..n_args].iter().any(|a| !a.is_finite()) || !read.is_finite() {
                if matches!(op, Op::AddV(..) | Op::SubV(..) | Op::MulV(..) | Op::DivV(..)) && a.is_finite() {
                    // The fused variable itself is the non-finite value read.
                } else {
                    // Carried over from an operand.
                    origin[top] = origins[..n_args].iter().find_map(|o| *o);
                    continue;
                }
            }
            let cause = match op {
                Op::Const(c) if c.is_infinite() => NonFiniteCause::Infinity,
                Op::Load(..) | Op::Time => NonFiniteCause::NonFiniteValue,
                Op::AddV(..) | Op::SubV(..) | Op::MulV(..) | Op::DivV(..) if !read.is_finite() => {
                    NonFiniteCause::NonFiniteValue
                }
                _ if divisor == Some(0.0) && a != 0.0 => NonFiniteCause::DivisionByZero,
                // 0^-n is 1/0^n.
                Op::Pow if a == 0.0 && b < 0.0 => NonFiniteCause::DivisionByZero,
                Op::Powi(n) if a == 0.0 && n < 0 => NonFiniteCause::DivisionByZero,
                Op::Func(Func::Ln | Func::Log | Func::Log10) if a == 0.0 => NonFiniteCause::LogOfZero,
                _ if result.is_nan() => NonFiniteCause::Invalid,
                _ => NonFiniteCause::Overflow,
            };
            let (start, end) = self.spans[k];
            origin[top] = Some(NonFinite { cause, start: start as usize, end: end as usize, value: result });
        }
        if st[0].is_finite() {
            None
        } else {
            origin[0]
        }
    }

    /// The value, if the expression doesn't depend on anything.
    pub fn is_constant(&self) -> Option<f64> {
        match self.ops[..] {
            [Op::Const(c)] => Some(c),
            _ => None,
        }
    }

    /// The variable slot the expression is, if it is one alone (`y1`): its value is
    /// `banks[bank][index]`, bit for bit.
    pub fn is_variable(&self) -> Option<Slot> {
        match self.ops[..] {
            [Op::Load(bank, index)] => Some(Slot::Var { bank, index }),
            _ => None,
        }
    }

    /// Every variable slot the expression reads, in order, with repeats; for dependency
    /// analysis (which inputs an output depends on).
    pub fn loads(&self) -> impl Iterator<Item = Slot> + '_ {
        self.ops.iter().filter_map(|op| match *op {
            Op::Load(bank, index)
            | Op::AddV(bank, index)
            | Op::SubV(bank, index)
            | Op::MulV(bank, index)
            | Op::DivV(bank, index) => Some(Slot::Var { bank, index }),
            Op::Time => Some(Slot::Time),
            _ => None,
        })
    }

    /// Number of operations, a rough measure of evaluation cost.
    pub fn len(&self) -> usize {
        self.ops.len()
    }

    /// Always false: every expression compiles to at least one operation.
    pub fn is_empty(&self) -> bool {
        self.ops.is_empty()
    }
}
