//! The tape: a flat register program compiled from a set of outputs.
//!
//! Compilation keeps only the nodes reachable from the outputs (dead-node
//! pruning), in graph order, and assigns registers with reuse: a temporary's
//! register is recycled after its last use. Constants live in registers
//! written once per [`Workspace`]; Var and Param leaves are loaded at the
//! start of each evaluation. Evaluation allocates nothing and checks each
//! op's domain inline; only when an output comes out non-finite does a
//! second, checking pass run to name the first node that produced a
//! non-finite value.

use crate::error::{EvalError, Leaf};
use crate::graph::{ExprId, Graph, Node};
use crate::op::Op;
use crate::scalar::Scalar;
use std::fmt;
use std::sync::atomic::{AtomicU64, Ordering};

static NEXT_TAPE_ID: AtomicU64 = AtomicU64::new(1);

#[derive(Clone, Copy, Debug)]
pub(crate) struct Instr {
    pub(crate) op: Op,
    pub(crate) dst: u32,
    pub(crate) a: u32,
    pub(crate) b: u32,
}

#[derive(Clone, Copy, Debug)]
struct Load {
    slot: u32,
    reg: u32,
}

#[derive(Clone, Copy, Debug)]
enum Event {
    Leaf(Leaf, u32),
    Const(u32),
}

/// A compiled evaluation program for a list of outputs. Independent of the
/// [`Graph`] once compiled.
#[derive(Clone, Debug)]
pub struct Tape {
    id: u64,
    instrs: Vec<Instr>,
    /// Graph node of each instruction (for errors and codegen).
    instr_nodes: Vec<ExprId>,
    consts: Vec<(u32, f64)>,
    var_loads: Vec<Load>,
    param_loads: Vec<Load>,
    /// Leaves and constants with their nodes, in node order (slow path).
    events: Vec<(ExprId, Event)>,
    outputs: Vec<u32>,
    nregs: usize,
    vars_len: usize,
    params_len: usize,
}

/// Reusable evaluation memory for one [`Tape`] (re-initialised
/// automatically, allocating once, if handed to a different tape).
#[derive(Clone, Debug)]
pub struct Workspace<S = f64> {
    tape_id: u64,
    regs: Vec<S>,
}

impl<S: Scalar> Default for Workspace<S> {
    fn default() -> Self {
        Workspace::new()
    }
}

impl<S: Scalar> Workspace<S> {
    /// An empty workspace; sized on first use.
    pub fn new() -> Self {
        Workspace {
            tape_id: 0,
            regs: Vec::new(),
        }
    }
}

impl Tape {
    /// Compile `outputs` of `g`.
    pub fn compile(g: &Graph, outputs: &[ExprId]) -> Tape {
        let order = g.reachable(outputs);
        let top = order.last().map_or(0, |l| l.index() + 1);
        // last use, as a position in `order`; outputs live to the end.
        let mut last_use = vec![0usize; top];
        for (p, &id) in order.iter().enumerate() {
            for c in g.node(id).args() {
                last_use[c.index()] = p;
            }
        }
        for o in outputs {
            last_use[o.index()] = usize::MAX;
        }
        let mut reg = vec![u32::MAX; top];
        let mut nregs: u32 = 0;
        let mut free: Vec<u32> = Vec::new();
        let mut consts = Vec::new();
        let mut var_loads = Vec::new();
        let mut param_loads = Vec::new();
        let mut events = Vec::new();
        let (mut vars_len, mut params_len) = (0usize, 0usize);
        // Leaves and constants first: their registers are live from the start.
        for &id in &order {
            let r = match *g.node(id) {
                Node::Const(c) => {
                    consts.push((nregs, c.get()));
                    events.push((id, Event::Const(nregs)));
                    nregs
                }
                Node::Var(slot) => {
                    var_loads.push(Load { slot, reg: nregs });
                    events.push((id, Event::Leaf(Leaf::Var(slot), nregs)));
                    vars_len = vars_len.max(slot as usize + 1);
                    nregs
                }
                Node::Param(slot) => {
                    param_loads.push(Load { slot, reg: nregs });
                    events.push((id, Event::Leaf(Leaf::Param(slot), nregs)));
                    params_len = params_len.max(slot as usize + 1);
                    nregs
                }
                Node::Unary(..) | Node::Binary(..) => continue,
            };
            reg[id.index()] = r;
            nregs += 1;
        }
        let is_const = |g: &Graph, id: ExprId| matches!(g.node(id), Node::Const(_));
        let mut instrs = Vec::new();
        let mut instr_nodes = Vec::new();
        for (p, &id) in order.iter().enumerate() {
            let (op, a, b) = match *g.node(id) {
                Node::Unary(op, a) => (op, a, a),
                Node::Binary(op, a, b) => (op, a, b),
                _ => continue,
            };
            let (ra, rb) = (reg[a.index()], reg[b.index()]);
            // Free operands whose last use is here (before allocating the
            // destination: reading then writing one register is fine).
            for (k, c) in [a, b].into_iter().enumerate() {
                if k == 1 && c == a {
                    break;
                }
                if last_use[c.index()] == p && !is_const(g, c) {
                    free.push(reg[c.index()]);
                }
            }
            let dst = free.pop().unwrap_or_else(|| {
                nregs += 1;
                nregs - 1
            });
            reg[id.index()] = dst;
            instrs.push(Instr {
                op,
                dst,
                a: ra,
                b: rb,
            });
            instr_nodes.push(id);
        }
        Tape {
            id: NEXT_TAPE_ID.fetch_add(1, Ordering::Relaxed),
            instrs,
            instr_nodes,
            consts,
            var_loads,
            param_loads,
            events,
            outputs: outputs.iter().map(|o| reg[o.index()]).collect(),
            nregs: nregs as usize,
            vars_len,
            params_len,
        }
    }

    /// Number of instructions (ops after pruning; leaves and constants excluded).
    pub fn len(&self) -> usize {
        self.instrs.len()
    }
    /// True when the tape has no instruction.
    pub fn is_empty(&self) -> bool {
        self.instrs.is_empty()
    }
    /// Number of registers of a workspace.
    pub fn num_registers(&self) -> usize {
        self.nregs
    }
    /// Number of outputs.
    pub fn num_outputs(&self) -> usize {
        self.outputs.len()
    }
    /// Minimum length of `vars` (1 + the largest Var slot used).
    pub fn vars_len(&self) -> usize {
        self.vars_len
    }
    /// Minimum length of `params` (1 + the largest Param slot used).
    pub fn params_len(&self) -> usize {
        self.params_len
    }
    pub(crate) fn id(&self) -> u64 {
        self.id
    }
    pub(crate) fn instructions(&self) -> &[Instr] {
        &self.instrs
    }
    pub(crate) fn constants(&self) -> &[(u32, f64)] {
        &self.consts
    }
    /// `(slot, register)` of each Var load.
    pub(crate) fn var_loads(&self) -> impl Iterator<Item = (u32, u32)> + '_ {
        self.var_loads.iter().map(|l| (l.slot, l.reg))
    }
    /// `(slot, register)` of each Param load.
    pub(crate) fn param_loads(&self) -> impl Iterator<Item = (u32, u32)> + '_ {
        self.param_loads.iter().map(|l| (l.slot, l.reg))
    }
    pub(crate) fn output_registers(&self) -> &[u32] {
        &self.outputs
    }

    /// The graph node computed by each instruction, in order.
    pub fn instruction_nodes(&self) -> &[ExprId] {
        &self.instr_nodes
    }

    /// A workspace sized for this tape.
    pub fn workspace<S: Scalar>(&self) -> Workspace<S> {
        let mut ws = Workspace::new();
        self.prepare(&mut ws);
        ws
    }

    fn prepare<S: Scalar>(&self, ws: &mut Workspace<S>) {
        if ws.tape_id != self.id || ws.regs.len() != self.nregs {
            ws.regs.clear();
            ws.regs.resize(self.nregs, S::from_f64(0.0));
            for &(r, c) in &self.consts {
                ws.regs[r as usize] = S::from_f64(c);
            }
            ws.tape_id = self.id;
        }
    }

    /// Evaluate all outputs into `out`. Allocation-free once `ws` has been
    /// used with this tape. Errors: a domain violation (first in graph
    /// order), a non-finite output (naming the first non-finite node), or
    /// wrong slice lengths.
    pub fn eval<S: Scalar>(
        &self,
        ws: &mut Workspace<S>,
        vars: &[S],
        params: &[S],
        out: &mut [S],
    ) -> Result<(), EvalError> {
        if out.len() != self.outputs.len() {
            return Err(EvalError::OutputLength {
                expected: self.outputs.len(),
                got: out.len(),
            });
        }
        if vars.len() < self.vars_len || params.len() < self.params_len {
            return Err(self.missing_input(vars.len(), params.len()));
        }
        self.prepare(ws);
        let r = &mut ws.regs[..];
        for l in &self.var_loads {
            r[l.reg as usize] = vars[l.slot as usize];
        }
        for l in &self.param_loads {
            r[l.reg as usize] = params[l.slot as usize];
        }
        assert!(r.len() == self.nregs);
        for (k, ins) in self.instrs.iter().enumerate() {
            // SAFETY: `compile` only emits register numbers < `nregs`, and
            // `prepare` sized `r` to exactly `nregs` (asserted above).
            let (x, y) = unsafe {
                (
                    *r.get_unchecked(ins.a as usize),
                    *r.get_unchecked(ins.b as usize),
                )
            };
            let v = match ins.op {
                // the common unchecked ops first, without the Result
                Op::Add => x + y,
                Op::Sub => x - y,
                Op::Mul => x * y,
                Op::Neg => -x,
                op => match op.eval_checked(x, y) {
                    Ok(v) => v,
                    Err(kind) => return Err(self.domain_error(k, kind, x, y)),
                },
            };
            // SAFETY: as above.
            unsafe { *r.get_unchecked_mut(ins.dst as usize) = v };
        }
        let mut finite = true;
        for (o, &reg) in out.iter_mut().zip(&self.outputs) {
            let v = r[reg as usize];
            finite &= v.value().is_finite();
            *o = v;
        }
        if finite {
            Ok(())
        } else {
            Err(self.find_non_finite(ws, vars, params))
        }
    }

    #[cold]
    fn domain_error<S: Scalar>(
        &self,
        k: usize,
        kind: crate::op::DomainKind,
        x: S,
        y: S,
    ) -> EvalError {
        let ins = self.instrs[k];
        EvalError::Domain {
            op: ins.op,
            kind,
            args: if ins.op.arity() == 1 {
                vec![x.value()]
            } else {
                vec![x.value(), y.value()]
            },
            node: self.instr_nodes[k],
        }
    }

    #[cold]
    fn missing_input(&self, nv: usize, np: usize) -> EvalError {
        let mut leaves: Vec<(u32, Leaf, usize)> = Vec::new();
        for l in &self.var_loads {
            if l.slot as usize >= nv {
                leaves.push((l.slot, Leaf::Var(l.slot), nv));
            }
        }
        for l in &self.param_loads {
            if l.slot as usize >= np {
                leaves.push((l.slot, Leaf::Param(l.slot), np));
            }
        }
        // The smallest missing Var slot first, then Params.
        leaves.sort_by_key(|&(s, leaf, _)| (matches!(leaf, Leaf::Param(_)), s));
        match leaves.first() {
            Some(&(_, leaf, len)) => EvalError::MissingInput { leaf, len },
            None => EvalError::MissingInput {
                leaf: Leaf::Var(0),
                len: nv,
            },
        }
    }

    /// Slow path: replay with a finiteness check after every step.
    #[cold]
    fn find_non_finite<S: Scalar>(
        &self,
        ws: &mut Workspace<S>,
        vars: &[S],
        params: &[S],
    ) -> EvalError {
        let r = &mut ws.regs[..];
        for l in &self.var_loads {
            r[l.reg as usize] = vars[l.slot as usize];
        }
        for l in &self.param_loads {
            r[l.reg as usize] = params[l.slot as usize];
        }
        // Non-finite inputs first (same rule as `Graph::eval`).
        for &(_, ev) in &self.events {
            if let Event::Leaf(leaf, reg) = ev {
                let v = r[reg as usize].value();
                if !v.is_finite() {
                    return EvalError::NonFiniteInput { leaf, value: v };
                }
            }
        }
        // Then constants and instructions merged in node order.
        let mut ev = self.events.iter().peekable();
        for (k, ins) in self.instrs.iter().enumerate() {
            let node = self.instr_nodes[k];
            while let Some(&&(cid, e)) = ev.peek() {
                if cid > node {
                    break;
                }
                ev.next();
                if let Event::Const(reg) = e {
                    let v = r[reg as usize].value();
                    if !v.is_finite() {
                        return EvalError::NonFinite {
                            op: None,
                            args: vec![],
                            value: v,
                            node: cid,
                        };
                    }
                }
            }
            let x = r[ins.a as usize];
            let y = r[ins.b as usize];
            let v = ins.op.eval(x, y);
            r[ins.dst as usize] = v;
            if !v.value().is_finite() {
                return EvalError::NonFinite {
                    op: Some(ins.op),
                    args: if ins.op.arity() == 1 {
                        vec![x.value()]
                    } else {
                        vec![x.value(), y.value()]
                    },
                    value: v.value(),
                    node,
                };
            }
        }
        for &(cid, e) in ev {
            if let Event::Const(reg) = e {
                let v = r[reg as usize].value();
                if !v.is_finite() {
                    return EvalError::NonFinite {
                        op: None,
                        args: vec![],
                        value: v,
                        node: cid,
                    };
                }
            }
        }
        // Unreachable in practice: some step must have produced the
        // non-finite output. Report the first non-finite output register.
        let v = self
            .outputs
            .iter()
            .map(|&o| r[o as usize].value())
            .find(|v| !v.is_finite())
            .unwrap_or(f64::NAN);
        EvalError::NonFinite {
            op: None,
            args: vec![],
            value: v,
            node: ExprId(0),
        }
    }
}

impl fmt::Display for Tape {
    /// One line per instruction: `r5 = sin(r2)        ; %7`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for &(r, c) in &self.consts {
            writeln!(f, "r{r} = {}", crate::display::fmt_const(c))?;
        }
        for l in &self.var_loads {
            writeln!(f, "r{} = vars[{}]", l.reg, l.slot)?;
        }
        for l in &self.param_loads {
            writeln!(f, "r{} = params[{}]", l.reg, l.slot)?;
        }
        for (ins, node) in self.instrs.iter().zip(&self.instr_nodes) {
            if ins.op.arity() == 1 {
                writeln!(f, "r{} = {}(r{})  ; {node}", ins.dst, ins.op, ins.a)?;
            } else {
                writeln!(
                    f,
                    "r{} = {}(r{}, r{})  ; {node}",
                    ins.dst, ins.op, ins.a, ins.b
                )?;
            }
        }
        let outs: Vec<String> = self.outputs.iter().map(|o| format!("r{o}")).collect();
        write!(f, "out = [{}]", outs.join(", "))
    }
}
