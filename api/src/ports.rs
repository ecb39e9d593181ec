//! An operator's ports, declared once: [`ports!`](crate::ports) writes the struct of typed
//! handles and the port declarations the runtime wires from, in the same order, so a handle and
//! its declaration cannot disagree (no name look-ups, no separate const list).

use crate::operator::PortDecl;

/// The ports of an operator kind ([`crate::Operator::Ports`]): written by [`ports!`](crate::ports).
pub trait Ports: Sized + Send + 'static {
    /// Input ports, in field order.
    const INPUTS: &'static [PortDecl];
    /// Output ports, in field order.
    const OUTPUTS: &'static [PortDecl];
    /// The handles: input `i` of [`Ports::INPUTS`] and output `j` of [`Ports::OUTPUTS`].
    fn handles() -> Self;
}

/// An operator without ports.
#[derive(Debug, Clone, Copy)]
pub struct NoPorts;

impl Ports for NoPorts {
    const INPUTS: &'static [PortDecl] = &[];
    const OUTPUTS: &'static [PortDecl] = &[];
    fn handles() -> Self {
        NoPorts
    }
}

/// The port name of a field: its identifier without a raw prefix (`r#in` is port `in`).
#[doc(hidden)]
pub const fn port_name(ident: &'static str) -> &'static str {
    match ident.as_bytes() {
        [b'r', b'#', rest @ ..] => match std::str::from_utf8(rest) {
            Ok(s) => s,
            Err(_) => panic!("not UTF-8"),
        },
        _ => ident,
    }
}

/// Declares the ports of an operator kind once, as a struct of typed handles:
///
/// ```
/// use palmflow_messages::{JointState, JointTorque, TaskStatus};
/// palmflow_api::ports! {
///     /// The damping operator's ports.
///     pub struct DampingPorts {
///         inputs {
///             /// The arm's joint state (the loop's trigger).
///             state: JointState,
///             /// Scales the gain while the task runs (may be left unwired).
///             task: TaskStatus => optional,
///         }
///         outputs {
///             torque: JointTorque,
///         }
///     }
/// }
/// use palmflow_api::Ports;
/// assert_eq!(DampingPorts::INPUTS.iter().map(|p| (p.name, p.required)).collect::<Vec<_>>(),
///            [("state", true), ("task", false)]);
/// let ports = DampingPorts::handles();
/// # let _ = (ports.state, ports.task, ports.torque);
/// ```
///
/// Each input may name modifiers of its declaration after `=>`: `optional` (may be left
/// unwired), `delayed` (a feedback edge, [`crate::InputMode::Delayed`]), `queued` (every
/// sample, [`crate::InputMode::Queued`]), `late` (read in the second phase of the tick,
/// [`crate::InputMode::Late`]), e.g. `torque: JointTorque => optional delayed`. A port
/// named by a keyword takes a raw identifier (`r#in: JointState` is port `in`); a port whose
/// field is named otherwise says so (`torque_in as "torque": JointTorque`, e.g. an input and
/// an output of the same name).
#[macro_export]
macro_rules! ports {
    (@name $field:ident) => { $crate::ports::port_name(stringify!($field)) };
    (@name $field:ident $name:literal) => { $name };
    (
        $(#[$attr:meta])*
        $vis:vis struct $name:ident {
            inputs { $( $(#[$iattr:meta])* $input:ident $(as $iname:literal)? : $ity:ty $(=> $($imod:ident)+)? ),* $(,)? }
            outputs { $( $(#[$oattr:meta])* $output:ident $(as $oname:literal)? : $oty:ty ),* $(,)? }
        }
    ) => {
        $(#[$attr])*
        #[derive(Debug, Clone, Copy)]
        $vis struct $name {
            $( $(#[$iattr])* pub $input: $crate::Input<$ity>, )*
            $( $(#[$oattr])* pub $output: $crate::Output<$oty>, )*
        }
        impl $crate::Ports for $name {
            const INPUTS: &'static [$crate::PortDecl] =
                &[ $( $crate::input::<$ity>($crate::ports!(@name $input $($iname)?)) $($( .$imod() )+)? ),* ];
            const OUTPUTS: &'static [$crate::PortDecl] = &[ $( $crate::output::<$oty>($crate::ports!(@name $output $($oname)?)) ),* ];
            #[allow(unused_assignments, unused_mut, unused_variables)]
            fn handles() -> Self {
                let mut i = 0usize;
                $( let $input = $crate::Input::<$ity>::at(i); i += 1; )*
                let mut o = 0usize;
                $( let $output = $crate::Output::<$oty>::at(o); o += 1; )*
                $name { $( $input, )* $( $output, )* }
            }
        }
    };
}
