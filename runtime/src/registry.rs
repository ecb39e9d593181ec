//! The registry of operator kinds and message types a binary knows.

use std::any::Any;

use palmflow_messages::{Message, MessageType, all_types};

use crate::node::{LNode, Loc, from_node};
use crate::operator::{DynOperator, Operator, OperatorError, ParamCheck, Params, PortDecl, Setup};

/// A parameter error, located in the graph file.
#[derive(Debug, Clone)]
pub(crate) struct ParamFailure {
    pub(crate) loc: Loc,
    pub(crate) field: String,
    pub(crate) message: String,
}

pub(crate) type BoxedParams = Box<dyn Any + Send>;

/// A registered operator kind: its ports and how to build it.
pub struct KindSpec {
    /// Kind name used in `kind:`.
    pub name: String,
    /// Declared inputs.
    pub inputs: &'static [PortDecl],
    /// Declared outputs.
    pub outputs: &'static [PortDecl],
    /// Owns time in lockstep graphs.
    pub clock_source: bool,
    pub(crate) parse_params: fn(Option<&LNode>, Loc) -> Result<BoxedParams, Vec<ParamFailure>>,
    pub(crate) build: fn(BoxedParams, &mut Setup) -> Result<Box<dyn DynOperator>, OperatorError>,
}

impl std::fmt::Debug for KindSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("KindSpec").field("name", &self.name).finish()
    }
}

impl KindSpec {
    /// Declared input `port`.
    pub fn input(&self, port: &str) -> Option<&PortDecl> {
        self.inputs.iter().find(|p| p.name == port)
    }
    /// Declared output `port`.
    pub fn output(&self, port: &str) -> Option<&PortDecl> {
        self.outputs.iter().find(|p| p.name == port)
    }
}

/// Operator kinds and message types. The binary builds one (the runtime depends on no operator
/// crate) and hands it to [`crate::cli::main_with`].
#[derive(Debug)]
pub struct Registry {
    kinds: Vec<KindSpec>,
    messages: Vec<MessageType>,
}

impl Default for Registry {
    fn default() -> Self {
        Self::new()
    }
}

impl Registry {
    /// A registry with no kinds and every type of `palmflow-messages`.
    pub fn new() -> Registry {
        Registry { kinds: Vec::new(), messages: all_types().to_vec() }
    }

    /// Registers operator kind `O` under `kind` (and the message types of its ports).
    pub fn add<O: Operator>(&mut self, kind: &str) -> &mut Self {
        assert!(self.kind(kind).is_none(), "operator kind `{kind}` registered twice");
        for p in <O::Ports as crate::Ports>::INPUTS.iter().chain(<O::Ports as crate::Ports>::OUTPUTS) {
            self.add_message_type(p.ty);
        }
        self.kinds.push(KindSpec {
            name: kind.to_owned(),
            inputs: <O::Ports as crate::Ports>::INPUTS,
            outputs: <O::Ports as crate::Ports>::OUTPUTS,
            clock_source: O::CLOCK_SOURCE,
            parse_params: parse_params::<O::Params>,
            build: build::<O>,
        });
        self
    }

    /// Registers message type `M` (for monitors and recorders).
    pub fn add_message<M: Message>(&mut self) -> &mut Self {
        self.add_message_type(MessageType::of::<M>());
        self
    }

    fn add_message_type(&mut self, ty: MessageType) {
        if !self.messages.iter().any(|m| m.name == ty.name) {
            self.messages.push(ty);
        }
    }

    /// The kind named `name`.
    pub fn kind(&self, name: &str) -> Option<&KindSpec> {
        self.kinds.iter().find(|k| k.name == name)
    }

    /// All kinds, in registration order.
    pub fn kinds(&self) -> &[KindSpec] {
        &self.kinds
    }

    /// The message type named `name`.
    pub fn message(&self, name: &str) -> Option<&MessageType> {
        self.messages.iter().find(|m| m.name == name)
    }

    /// All message types.
    pub fn messages(&self) -> &[MessageType] {
        &self.messages
    }
}

fn parse_params<P: Params>(node: Option<&LNode>, op_loc: Loc) -> Result<BoxedParams, Vec<ParamFailure>> {
    let params: P = match node {
        None => P::default(),
        Some(n) if matches!(n.node, crate::node::Node::Null) => P::default(),
        Some(n) => match from_node::<P>(n) {
            Ok(p) => p,
            Err(e) => {
                return Err(vec![ParamFailure {
                    loc: e.loc.unwrap_or(n.loc),
                    field: e.path.unwrap_or_default(),
                    message: e.message,
                }]);
            }
        },
    };
    let mut check = ParamCheck::default();
    params.validate(&mut check);
    if check.issues.is_empty() {
        return Ok(Box::new(params));
    }
    Err(check
        .issues
        .into_iter()
        .map(|i| {
            let loc = node.and_then(|n| n.path(&i.field)).map(|n| n.loc).or(node.map(|n| n.loc)).unwrap_or(op_loc);
            ParamFailure { loc, message: format!("{} (found {})", i.rule, i.value), field: i.field }
        })
        .collect())
}

fn build<O: Operator>(params: BoxedParams, setup: &mut Setup) -> Result<Box<dyn DynOperator>, OperatorError> {
    let params = params.downcast::<O::Params>().expect("params parsed by the same kind");
    Ok(Box::new(O::new(*params, <O::Ports as crate::Ports>::handles(), setup)?))
}
