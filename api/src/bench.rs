//! [`OperatorBench`]: one operator ticked by hand, without a runtime, a graph or a transport, for
//! an operator crate's own tests. It builds the operator as the runtime does (parameters checked
//! by [`Params::validate`], the named inputs wired, relative paths from a base folder), and the
//! runtime's rules hold: an input set since the last tick is fresh for one tick, its sequence
//! number counts up by one per sample (the runtime, not the operator, owns it), an output is
//! there only if the last tick wrote it.

use std::path::Path;

use palmflow_messages::Message;

use crate::Ports;
use crate::operator::{DynOperator, Io, Operator, OperatorError, ParamCheck, Params, PortDecl, RunEnd, Setup};

/// One operator of kind `O`, ticked by hand.
pub struct OperatorBench<O: Operator> {
    op: O,
    io: Io,
    started: bool,
    /// Samples written per output so far.
    published: Vec<u64>,
    /// Operator name, as in a graph.
    name: String,
}

impl<O: Operator> OperatorBench<O> {
    /// Builds `O` named `name` from `params`, with the inputs named in `wired` connected
    /// (required inputs must be among them, as the graph loader demands); relative paths in
    /// the parameters are taken from `base_dir`. A parameter that breaks a rule is an
    /// [`OperatorError::Setup`] naming the field.
    pub fn new(
        name: &str,
        params: O::Params,
        wired: &[&str],
        base_dir: impl AsRef<Path>,
    ) -> Result<Self, OperatorError> {
        let setup_err = |message: String| OperatorError::Setup { operator: name.into(), message };
        let mut check = ParamCheck::default();
        params.validate(&mut check);
        if let Some(i) = check.issues().first() {
            return Err(setup_err(format!("params.{}: {} (got {})", i.field, i.rule, i.value)));
        }
        if let Some(w) = wired.iter().find(|w| !<O::Ports as Ports>::INPUTS.iter().any(|p| p.name == **w)) {
            return Err(setup_err(format!("no input port `{w}` to wire")));
        }
        if let Some(p) = <O::Ports as Ports>::INPUTS.iter().find(|p| p.required && !wired.contains(&p.name)) {
            return Err(setup_err(format!("required input `{}` is not wired", p.name)));
        }
        let wired_flags = <O::Ports as Ports>::INPUTS.iter().map(|p| wired.contains(&p.name)).collect();
        let mut setup = Setup::new(name, "bench", wired_flags);
        setup.base_dir = base_dir.as_ref().to_path_buf();
        let op = O::new(params, O::Ports::handles(), &mut setup)?;
        Ok(OperatorBench {
            op,
            io: Io::new(name, <O::Ports as Ports>::INPUTS, <O::Ports as Ports>::OUTPUTS),
            started: false,
            published: vec![0; <O::Ports as Ports>::OUTPUTS.len()],
            name: name.into(),
        })
    }

    fn port(decls: &[PortDecl], name: &str, ty: &str, what: &str) -> usize {
        let i = decls.iter().position(|p| p.name == name).unwrap_or_else(|| panic!("no {what} port `{name}`"));
        assert_eq!(decls[i].ty.name, ty, "{what} `{name}` is declared as {}", decls[i].ty.name);
        i
    }

    /// A sample on input `input`, visible from the next tick, stamped `stamp_ns`. Panics if
    /// there is no such input of type `M` (a bug in the test).
    pub fn set<M: Message>(&mut self, input: &str, value: &M, stamp_ns: u64) {
        let slot = &mut self.io.inputs[Self::port(<O::Ports as Ports>::INPUTS, input, M::NAME, "input")];
        slot.value.downcast_mut::<M>().expect("type checked").clone_from(value);
        slot.meta.seq += 1;
        slot.meta.stamp_ns = stamp_ns;
        slot.has = true;
        slot.fresh = true;
    }

    /// One activation at graph time `now_ns` (the first one calls [`Operator::start`] first):
    /// [`Operator::tick`], then [`Operator::tick_late`] (the late inputs are those set before
    /// this call, as if the rest of the loop had produced them).
    pub fn tick(&mut self, now_ns: u64) -> Result<(), OperatorError> {
        self.io.now_ns = now_ns;
        self.io.outputs.iter_mut().for_each(|o| o.dirty = false);
        if !self.started {
            self.started = true;
            DynOperator::start(&mut self.op, &mut self.io)?;
        }
        let r = DynOperator::tick(&mut self.op, &mut self.io)
            .and_then(|()| DynOperator::tick_late(&mut self.op, &mut self.io));
        self.io.inputs.iter_mut().for_each(|i| i.fresh = false);
        // Number what was written, as the runtime does when it publishes.
        let decls = <O::Ports as Ports>::OUTPUTS;
        for ((slot, n), decl) in self.io.outputs.iter_mut().zip(&mut self.published).zip(decls) {
            if slot.dirty {
                *n += 1;
                (decl.erased.set_seq)(&mut *slot.value, *n);
            }
        }
        r
    }

    /// What the last tick wrote on output `output`, if it wrote it (numbered as the runtime
    /// numbers a stream's samples: `seq` 1, 2, ...). Panics if there is no such output of type
    /// `M`.
    pub fn output<M: Message>(&self, output: &str) -> Option<&M> {
        let slot = &self.io.outputs[Self::port(<O::Ports as Ports>::OUTPUTS, output, M::NAME, "output")];
        slot.dirty.then(|| slot.value.downcast_ref::<M>().expect("type checked"))
    }

    /// The operator called [`crate::Io::finish`].
    pub fn finished(&self) -> bool {
        self.io.finished
    }

    /// Ends the run: [`Operator::stop`], then the operator's part of the run summary.
    pub fn report(mut self) -> Option<serde_json::Value> {
        DynOperator::stop(&mut self.op);
        let run = RunEnd { graph: "bench", machine: &self.name, run_dir: None, wall_s: 0.0, units: &[], error: None };
        DynOperator::report(&mut self.op, &run)
    }

    /// The operator itself.
    pub fn operator(&self) -> &O {
        &self.op
    }
}
