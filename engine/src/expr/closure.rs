//! A compiled expression's operations turned into a tree of closures, once, for
//! evaluation: each node calls its operands' closures and applies its operation, so an
//! evaluation has no operation dispatch and no stack; leaves (a constant, a variable, a
//! constant times a variable) are folded into the node that reads them, so `k*x`, `x + y`
//! and `k*x*y` are one closure call each.
//!
//! The tree is built by running the stack machine's operations symbolically (a stack of
//! nodes instead of values), so it applies the same IEEE operations to the same operands
//! and gives the same values bit for bit. Operands are evaluated left to right; without
//! side effects the order does not change a value, nor does leaving out an operand whose
//! value cannot change the result (the branch of an `if` not taken, the right side of
//! `&&` after a false left one).

use std::sync::Arc;

use super::compile::{load, Op};
use super::{apply_binary, apply_func1, apply_unary, truth, BinaryOp, UnaryOp};

/// A closure of the tree: the value at time `t` over `banks`.
pub(super) type Eval = Arc<dyn Fn(f64, &[&[f64]]) -> f64 + Send + Sync>;

/// A node of the tree, with its leaves kept apart so that the node above can read them
/// directly.
#[derive(Clone)]
pub(crate) enum Node {
    Const(f64),
    Var(u8, u32),
    /// `c * var`, in that order: a rate constant or a gain, the commonest product.
    Scaled(f64, u8, u32),
    Time,
    Closure(Eval),
}

impl Node {
    /// The value at time `t` over `banks`.
    #[inline]
    pub(super) fn eval(&self, t: f64, banks: &[&[f64]]) -> f64 {
        match self {
            Node::Const(c) => *c,
            Node::Var(b, i) => load(banks, *b, *i),
            Node::Scaled(c, b, i) => *c * load(banks, *b, *i),
            Node::Time => t,
            Node::Closure(f) => f(t, banks),
        }
    }
}

/// The node `f(a)`.
fn unary(a: Node, f: impl Fn(f64) -> f64 + Copy + Send + Sync + 'static) -> Node {
    let g: Eval = match a {
        Node::Const(c) => return Node::Const(f(c)),
        Node::Var(b, i) => Arc::new(move |_, banks| f(load(banks, b, i))),
        Node::Scaled(c, b, i) => Arc::new(move |_, banks| f(c * load(banks, b, i))),
        Node::Time => Arc::new(move |t, _| f(t)),
        Node::Closure(a) => Arc::new(move |t, banks| f(a(t, banks))),
    };
    Node::Closure(g)
}

/// The node `f(a, b)`, a closure specialised for the kinds of its operands.
fn binary(a: Node, b: Node, f: impl Fn(f64, f64) -> f64 + Copy + Send + Sync + 'static) -> Node {
    use Node::{Closure as C, Const as K, Scaled as S, Var as V};
    let g: Eval = match (a, b) {
        (S(c, ba, ia), V(bb, ib)) => Arc::new(move |_, s| f(c * load(s, ba, ia), load(s, bb, ib))),
        (S(c, ba, ia), C(q)) => Arc::new(move |t, s| f(c * load(s, ba, ia), q(t, s))),
        (C(p), S(c, bb, ib)) => Arc::new(move |t, s| f(p(t, s), c * load(s, bb, ib))),
        (S(c, ba, ia), S(d, bb, ib)) => Arc::new(move |_, s| f(c * load(s, ba, ia), d * load(s, bb, ib))),
        (K(x), K(y)) => return K(f(x, y)),
        (K(x), V(bb, ib)) => Arc::new(move |_, s| f(x, load(s, bb, ib))),
        (V(ba, ia), K(y)) => Arc::new(move |_, s| f(load(s, ba, ia), y)),
        (V(ba, ia), V(bb, ib)) => Arc::new(move |_, s| f(load(s, ba, ia), load(s, bb, ib))),
        (C(p), K(y)) => Arc::new(move |t, s| f(p(t, s), y)),
        (C(p), V(bb, ib)) => Arc::new(move |t, s| f(p(t, s), load(s, bb, ib))),
        (K(x), C(q)) => Arc::new(move |t, s| f(x, q(t, s))),
        (V(ba, ia), C(q)) => Arc::new(move |t, s| f(load(s, ba, ia), q(t, s))),
        (C(p), C(q)) => Arc::new(move |t, s| f(p(t, s), q(t, s))),
        // Time is rare, and so are the other pairs with a product: read them through a node.
        (a, b) => Arc::new(move |t, s| f(a.eval(t, s), b.eval(t, s))),
    };
    C(g)
}

/// The node `a * var`: the leaf `c * var` for a constant `a` (the same product).
fn scaled_or_product(a: Node, bank: u8, index: u32) -> Node {
    match a {
        Node::Const(c) => Node::Scaled(c, bank, index),
        a => binary(a, Node::Var(bank, index), |a, b| a * b),
    }
}

/// `if cond then th else el`, evaluating only the branch taken: the stack machine
/// evaluates both, but a branch has no effect besides its value.
fn select(cond: Node, th: Node, el: Node) -> Node {
    Node::Closure(Arc::new(move |t, s| if cond.eval(t, s) != 0.0 { th.eval(t, s) } else { el.eval(t, s) }))
}

/// `a && b` (`and`) or `a || b`, evaluating `b` only when `a` leaves the answer open.
fn logical(a: Node, b: Node, and: bool) -> Node {
    Node::Closure(if and {
        Arc::new(move |t, s| truth(a.eval(t, s) != 0.0 && b.eval(t, s) != 0.0))
    } else {
        Arc::new(move |t, s| truth(a.eval(t, s) != 0.0 || b.eval(t, s) != 0.0))
    })
}

/// The tree of `ops` (postfix, as [`super::compile`] emits them), or `None` if they are
/// malformed (the compiler never emits such).
pub(super) fn build(ops: &[Op]) -> Option<Node> {
    let mut stack: Vec<Node> = Vec::new();
    for &op in ops {
        let node = match op {
            Op::Const(c) => Node::Const(c),
            Op::Load(b, i) => Node::Var(b, i),
            Op::Time => Node::Time,
            Op::Neg => unary(stack.pop()?, |a| -a),
            Op::Not => unary(stack.pop()?, |a| apply_unary(UnaryOp::Not, a)),
            Op::Func(f) => unary(stack.pop()?, move |a| apply_func1(f, a)),
            Op::Square => unary(stack.pop()?, |a| a * a),
            Op::Powi(n) => unary(stack.pop()?, move |a| a.powi(n)),
            Op::AddC(c) => binary(stack.pop()?, Node::Const(c), |a, b| a + b),
            Op::SubC(c) => binary(stack.pop()?, Node::Const(c), |a, b| a - b),
            Op::MulC(c) => binary(stack.pop()?, Node::Const(c), |a, b| a * b),
            Op::DivC(c) => binary(stack.pop()?, Node::Const(c), |a, b| a / b),
            Op::AddV(b, i) => binary(stack.pop()?, Node::Var(b, i), |a, b| a + b),
            Op::SubV(b, i) => binary(stack.pop()?, Node::Var(b, i), |a, b| a - b),
            Op::MulV(b, i) => scaled_or_product(stack.pop()?, b, i),
            Op::DivV(b, i) => binary(stack.pop()?, Node::Var(b, i), |a, b| a / b),
            Op::If => {
                let el = stack.pop()?;
                let th = stack.pop()?;
                let cond = stack.pop()?;
                select(cond, th, el)
            }
            _ => {
                let b = stack.pop()?;
                let a = stack.pop()?;
                match op {
                    Op::Add => binary(a, b, |a, b| a + b),
                    Op::Sub => binary(a, b, |a, b| a - b),
                    Op::Mul => match b {
                        Node::Var(bank, index) => scaled_or_product(a, bank, index),
                        b => binary(a, b, |a, b| a * b),
                    },
                    Op::Div => binary(a, b, |a, b| a / b),
                    Op::Pow => binary(a, b, |a, b| a.powf(b)),
                    Op::Lt => binary(a, b, |a, b| apply_binary(BinaryOp::Lt, a, b)),
                    Op::Le => binary(a, b, |a, b| apply_binary(BinaryOp::Le, a, b)),
                    Op::Gt => binary(a, b, |a, b| apply_binary(BinaryOp::Gt, a, b)),
                    Op::Ge => binary(a, b, |a, b| apply_binary(BinaryOp::Ge, a, b)),
                    Op::Eq => binary(a, b, |a, b| apply_binary(BinaryOp::Eq, a, b)),
                    Op::Ne => binary(a, b, |a, b| apply_binary(BinaryOp::Ne, a, b)),
                    Op::And => logical(a, b, true),
                    Op::Or => logical(a, b, false),
                    Op::Atan2 => binary(a, b, |a, b| a.atan2(b)),
                    Op::Min => binary(a, b, |a, b| a.min(b)),
                    Op::Max => binary(a, b, |a, b| a.max(b)),
                    _ => return None,
                }
            }
        };
        stack.push(node);
    }
    match stack.len() {
        1 => stack.pop(),
        _ => None,
    }
}

impl std::fmt::Debug for Node {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Node::Const(c) => write!(f, "Const({c})"),
            Node::Var(b, i) => write!(f, "Var({b}, {i})"),
            Node::Scaled(c, b, i) => write!(f, "Scaled({c}, {b}, {i})"),
            Node::Time => f.write_str("Time"),
            Node::Closure(_) => f.write_str("Closure"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_constant_times_a_variable_is_a_leaf_with_the_products_bits() {
        let banks: [&[f64]; 2] = [&[1.0, 3.0], &[0.0]];
        for ops in [vec![Op::Const(2.0), Op::MulV(0, 1)], vec![Op::Const(2.0), Op::Load(0, 1), Op::Mul]] {
            let node = build(&ops).expect("well-formed");
            assert!(matches!(node, Node::Scaled(c, 0, 1) if c == 2.0), "{ops:?}: {node:?}");
            assert_eq!(node.eval(0.0, &banks), 6.0);
        }
        // -0.0 * 0.0 is -0.0, as the stack machine's product.
        let node = build(&[Op::Const(-0.0), Op::MulV(1, 0)]).expect("well-formed");
        assert_eq!(node.eval(0.0, &banks).to_bits(), (-0.0f64).to_bits());
        // A product of the leaf and a variable is one closure over both.
        let node = build(&[Op::Const(2.0), Op::MulV(0, 1), Op::MulV(0, 0)]).expect("well-formed");
        assert!(matches!(node, Node::Closure(_)));
        assert_eq!(node.eval(0.0, &banks), 6.0);
    }
}
