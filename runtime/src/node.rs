//! A located YAML tree and a serde `Deserializer` over it.
//!
//! The graph file is parsed once by serde-saphyr into a [`Node`] tree whose every value and key
//! carries its line and column. Each section and each operator (and each operator's `params`, into
//! its kind's own typed struct) is then deserialised from its subtree, so that one bad operator
//! does not hide the errors of the others, and every error points at the exact key or value.
//! NaN is rejected for every floating-point field here, whatever the target type.

use std::fmt;

use serde::de::{self, DeserializeSeed, IntoDeserializer, MapAccess, SeqAccess, Visitor};
use serde_saphyr::Spanned;

/// Line and column (1-based) in the graph file; `0:0` when unknown (e.g. a `--set` override).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Loc {
    /// 1-based line.
    pub line: u32,
    /// 1-based column.
    pub column: u32,
}

impl Loc {
    pub(crate) fn of<T>(s: &Spanned<T>) -> Loc {
        Loc { line: s.referenced.line() as u32, column: s.referenced.column() as u32 }
    }
}

impl fmt::Display for Loc {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}", self.line, self.column)
    }
}

/// A YAML value with locations.
#[derive(Clone, Debug, PartialEq)]
pub enum Node {
    /// `~`, `null` or empty.
    Null,
    /// `true` / `false`.
    Bool(bool),
    /// Integer that fits in i64.
    Int(i64),
    /// Unsigned integer above i64::MAX.
    UInt(u64),
    /// Float (NaN and infinities pass through to be rejected or accepted by the target).
    Float(f64),
    /// String scalar.
    Str(String),
    /// Sequence.
    Seq(Vec<LNode>),
    /// Mapping, in file order.
    Map(Vec<(LKey, LNode)>),
}

/// A located node.
#[derive(Clone, Debug, PartialEq)]
pub struct LNode {
    /// The value.
    pub node: Node,
    /// Where it starts.
    pub loc: Loc,
}

/// A located mapping key.
#[derive(Clone, Debug, PartialEq)]
pub struct LKey {
    /// Key text.
    pub name: String,
    /// Where it starts.
    pub loc: Loc,
}

impl LNode {
    /// Value for `key` if this is a mapping that has it.
    pub fn get(&self, key: &str) -> Option<&LNode> {
        match &self.node {
            Node::Map(entries) => entries.iter().find(|(k, _)| k.name == key).map(|(_, v)| v),
            _ => None,
        }
    }

    /// Location of `key` itself (the key, not its value).
    pub fn key_loc(&self, key: &str) -> Option<Loc> {
        match &self.node {
            Node::Map(entries) => entries.iter().find(|(k, _)| k.name == key).map(|(k, _)| k.loc),
            _ => None,
        }
    }

    /// Mapping entries (empty for non-mappings).
    pub fn entries(&self) -> &[(LKey, LNode)] {
        match &self.node {
            Node::Map(entries) => entries,
            _ => &[],
        }
    }

    /// Follows a dotted path of mapping keys (`a.b.c`).
    pub fn path(&self, path: &str) -> Option<&LNode> {
        path.split('.').try_fold(self, |n, k| n.get(k))
    }

    /// Short description of the kind of value, for messages.
    pub fn describe(&self) -> String {
        match &self.node {
            Node::Null => "null".into(),
            Node::Bool(b) => format!("boolean `{b}`"),
            Node::Int(i) => format!("integer `{i}`"),
            Node::UInt(i) => format!("integer `{i}`"),
            Node::Float(x) => format!("float `{x}`"),
            Node::Str(s) => format!("string \"{s}\""),
            Node::Seq(_) => "a sequence".into(),
            Node::Map(_) => "a mapping".into(),
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Parsing a Node tree with serde-saphyr.

struct RawNode(Node);

impl<'de> de::Deserialize<'de> for RawNode {
    fn deserialize<D: de::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(RawVisitor).map(RawNode)
    }
}

struct RawVisitor;

impl<'de> Visitor<'de> for RawVisitor {
    type Value = Node;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("any YAML value")
    }
    fn visit_bool<E>(self, v: bool) -> Result<Node, E> {
        Ok(Node::Bool(v))
    }
    fn visit_i64<E>(self, v: i64) -> Result<Node, E> {
        Ok(Node::Int(v))
    }
    fn visit_u64<E>(self, v: u64) -> Result<Node, E> {
        Ok(i64::try_from(v).map(Node::Int).unwrap_or(Node::UInt(v)))
    }
    fn visit_i128<E: de::Error>(self, v: i128) -> Result<Node, E> {
        i64::try_from(v).map(Node::Int).map_err(|_| E::custom("integer out of range"))
    }
    fn visit_u128<E: de::Error>(self, v: u128) -> Result<Node, E> {
        let v = u64::try_from(v).map_err(|_| E::custom("integer out of range"))?;
        Ok(i64::try_from(v).map(Node::Int).unwrap_or(Node::UInt(v)))
    }
    fn visit_f64<E>(self, v: f64) -> Result<Node, E> {
        Ok(Node::Float(v))
    }
    fn visit_str<E>(self, v: &str) -> Result<Node, E> {
        Ok(Node::Str(v.to_owned()))
    }
    fn visit_string<E>(self, v: String) -> Result<Node, E> {
        Ok(Node::Str(v))
    }
    fn visit_unit<E>(self) -> Result<Node, E> {
        Ok(Node::Null)
    }
    fn visit_none<E>(self) -> Result<Node, E> {
        Ok(Node::Null)
    }
    fn visit_some<D: de::Deserializer<'de>>(self, d: D) -> Result<Node, D::Error> {
        d.deserialize_any(RawVisitor)
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Node, A::Error> {
        let mut items = Vec::new();
        while let Some(item) = seq.next_element::<Spanned<RawNode>>()? {
            items.push(LNode { loc: Loc::of(&item), node: item.value.0 });
        }
        Ok(Node::Seq(items))
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Node, A::Error> {
        let mut entries = Vec::new();
        while let Some(key) = map.next_key::<Spanned<RawNode>>()? {
            let name = match &key.value.0 {
                Node::Str(s) => s.clone(),
                Node::Int(i) => i.to_string(),
                Node::UInt(i) => i.to_string(),
                Node::Bool(b) => b.to_string(),
                Node::Float(x) => x.to_string(),
                Node::Null => "~".into(),
                _ => return Err(de::Error::custom("mapping keys must be scalars")),
            };
            let value = map.next_value::<Spanned<RawNode>>()?;
            entries.push((LKey { name, loc: Loc::of(&key) }, LNode { loc: Loc::of(&value), node: value.value.0 }));
        }
        Ok(Node::Map(entries))
    }
}

/// A YAML syntax (or structure) error that stops parsing.
#[derive(Debug, Clone)]
pub struct SyntaxError {
    /// Where, when known.
    pub loc: Loc,
    /// What.
    pub message: String,
}

/// Parses YAML text into a located tree.
pub fn parse_yaml(text: &str) -> Result<LNode, SyntaxError> {
    let mut options = serde_saphyr::Options::default();
    options.with_snippet = false;
    options.non_finite_float_policy = serde_saphyr::NonFiniteFloatPolicy::PassThrough;
    options.duplicate_keys = serde_saphyr::DuplicateKeyPolicy::PassThrough;
    match serde_saphyr::from_str_with_options::<Spanned<RawNode>>(text, options) {
        Ok(root) => Ok(LNode { loc: Loc::of(&root), node: root.value.0 }),
        Err(e) => {
            let loc =
                e.location().map(|l| Loc { line: l.line() as u32, column: l.column() as u32 }).unwrap_or_default();
            let mut message = e.without_snippet().to_string();
            // serde-saphyr appends " at line L, column C"; the location is printed in front.
            if let Some(i) = message.find(" at line ") {
                message.truncate(i);
            }
            Err(SyntaxError { loc, message: format!("YAML syntax error: {message}") })
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Deserializing from a Node tree.

/// An error deserialising a subtree: innermost location, dotted path of the field.
#[derive(Debug, Clone, PartialEq)]
pub struct NodeError {
    /// Where.
    pub loc: Option<Loc>,
    /// Dotted path of the field, relative to the subtree root (empty for the root).
    pub path: Option<String>,
    /// What.
    pub message: String,
}

impl fmt::Display for NodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}
impl std::error::Error for NodeError {}
impl de::Error for NodeError {
    fn custom<T: fmt::Display>(msg: T) -> Self {
        NodeError { loc: None, path: None, message: msg.to_string() }
    }
}

impl NodeError {
    fn at(mut self, loc: Loc, path: &str) -> Self {
        if self.loc.is_none() {
            self.loc = Some(loc);
        }
        if self.path.is_none() {
            self.path = Some(path.to_owned());
        }
        self
    }
}

/// Deserialises `T` from a located subtree.
pub fn from_node<T: de::DeserializeOwned>(node: &LNode) -> Result<T, NodeError> {
    T::deserialize(NodeDe { node, path: String::new() })
}

struct NodeDe<'a> {
    node: &'a LNode,
    path: String,
}

fn join(path: &str, key: &str) -> String {
    if path.is_empty() { key.to_owned() } else { format!("{path}.{key}") }
}

impl<'a> NodeDe<'a> {
    fn fail<T>(&self, e: NodeError) -> Result<T, NodeError> {
        Err(e.at(self.node.loc, &self.path))
    }
    fn any<'de, V: Visitor<'de>>(self, v: V) -> Result<V::Value, NodeError> {
        let loc = self.node.loc;
        let path = self.path.clone();
        let r = match &self.node.node {
            Node::Null => v.visit_unit(),
            Node::Bool(b) => v.visit_bool(*b),
            Node::Int(i) => v.visit_i64(*i),
            Node::UInt(i) => v.visit_u64(*i),
            Node::Float(x) if x.is_nan() => {
                return self.fail(de::Error::custom("NaN is not allowed: give a number"));
            }
            Node::Float(x) => v.visit_f64(*x),
            Node::Str(s) => v.visit_str(s),
            Node::Seq(items) => v.visit_seq(SeqDe { items: items.iter(), path: &self.path, index: 0 }),
            Node::Map(entries) => v.visit_map(MapDe { entries: entries.iter(), path: &self.path, value: None }),
        };
        r.map_err(|e| e.at(loc, &path))
    }
}

impl<'de, 'a> de::Deserializer<'de> for NodeDe<'a> {
    type Error = NodeError;

    fn deserialize_any<V: Visitor<'de>>(self, v: V) -> Result<V::Value, NodeError> {
        self.any(v)
    }

    fn deserialize_option<V: Visitor<'de>>(self, v: V) -> Result<V::Value, NodeError> {
        match self.node.node {
            Node::Null => v.visit_none(),
            _ => {
                let (loc, path) = (self.node.loc, self.path.clone());
                v.visit_some(self).map_err(|e| e.at(loc, &path))
            }
        }
    }

    fn deserialize_enum<V: Visitor<'de>>(
        self,
        _name: &'static str,
        _variants: &'static [&'static str],
        v: V,
    ) -> Result<V::Value, NodeError> {
        let (loc, path) = (self.node.loc, self.path.clone());
        match &self.node.node {
            Node::Str(s) => v.visit_enum(de::value::StrDeserializer::<NodeError>::new(s)).map_err(|e| e.at(loc, &path)),
            _ => self
                .fail(de::Error::custom(format!("expected one of the variant names, found {}", self.node.describe()))),
        }
    }

    fn deserialize_newtype_struct<V: Visitor<'de>>(self, _name: &'static str, v: V) -> Result<V::Value, NodeError> {
        v.visit_newtype_struct(self)
    }

    fn deserialize_unit<V: Visitor<'de>>(self, v: V) -> Result<V::Value, NodeError> {
        self.any(v)
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string
        bytes byte_buf unit_struct seq tuple tuple_struct map struct identifier ignored_any
    }
}

struct SeqDe<'a> {
    items: std::slice::Iter<'a, LNode>,
    path: &'a str,
    index: usize,
}

impl<'de, 'a> SeqAccess<'de> for SeqDe<'a> {
    type Error = NodeError;
    fn next_element_seed<T: DeserializeSeed<'de>>(&mut self, seed: T) -> Result<Option<T::Value>, NodeError> {
        match self.items.next() {
            None => Ok(None),
            Some(node) => {
                let path = format!("{}[{}]", self.path, self.index);
                self.index += 1;
                seed.deserialize(NodeDe { node, path }).map(Some)
            }
        }
    }
    fn size_hint(&self) -> Option<usize> {
        Some(self.items.len())
    }
}

struct MapDe<'a> {
    entries: std::slice::Iter<'a, (LKey, LNode)>,
    path: &'a str,
    value: Option<(&'a LKey, &'a LNode)>,
}

impl<'de, 'a> MapAccess<'de> for MapDe<'a> {
    type Error = NodeError;
    fn next_key_seed<K: DeserializeSeed<'de>>(&mut self, seed: K) -> Result<Option<K::Value>, NodeError> {
        match self.entries.next() {
            None => Ok(None),
            Some((k, v)) => {
                self.value = Some((k, v));
                let key_path = join(self.path, &k.name);
                seed.deserialize(k.name.as_str().into_deserializer())
                    .map(Some)
                    .map_err(|e: NodeError| e.at(k.loc, &key_path))
            }
        }
    }
    fn next_value_seed<V: DeserializeSeed<'de>>(&mut self, seed: V) -> Result<V::Value, NodeError> {
        let (k, node) = self.value.take().expect("serde calls next_value after next_key");
        seed.deserialize(NodeDe { node, path: join(self.path, &k.name) })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(serde::Deserialize, Debug, Default, PartialEq)]
    #[serde(deny_unknown_fields, default)]
    struct P {
        gain: f64,
        name: String,
        v: Vec<u32>,
        inner: Inner,
    }
    #[derive(serde::Deserialize, Debug, Default, PartialEq)]
    #[serde(deny_unknown_fields, default)]
    struct Inner {
        k: u8,
    }

    #[test]
    fn locations_and_paths() {
        let root = parse_yaml("a:\n  gain: 2\n  v: [1, 2]\n  inner: { k: 3 }\n").unwrap();
        let p: P = from_node(root.get("a").unwrap()).unwrap();
        assert_eq!(p, P { gain: 2.0, name: String::new(), v: vec![1, 2], inner: Inner { k: 3 } });

        let root = parse_yaml("a:\n  gain: 2\n  inner: { k: 300 }\n").unwrap();
        let e = from_node::<P>(root.get("a").unwrap()).unwrap_err();
        assert_eq!(e.loc, Some(Loc { line: 3, column: 15 }), "{e:?}");
        assert_eq!(e.path.as_deref(), Some("inner.k"));

        let root = parse_yaml("a:\n  gain: 2\n  bogus: 1\n").unwrap();
        let e = from_node::<P>(root.get("a").unwrap()).unwrap_err();
        assert_eq!(e.loc, Some(Loc { line: 3, column: 3 }), "{e:?}");
        assert!(e.message.contains("unknown field `bogus`"), "{e:?}");

        let root = parse_yaml("a: { gain: .nan }\n").unwrap();
        let e = from_node::<P>(root.get("a").unwrap()).unwrap_err();
        assert!(e.message.contains("NaN"), "{e:?}");
        assert_eq!(e.path.as_deref(), Some("gain"));

        let root = parse_yaml("a: { name: 5, v: [1, x] }\n").unwrap();
        let e = from_node::<P>(root.get("a").unwrap()).unwrap_err();
        assert_eq!(e.path.as_deref(), Some("name"), "{e:?}");
    }

    #[test]
    fn syntax_error_has_location() {
        let e = parse_yaml("a: [1, 2\nb: 3\n").unwrap_err();
        assert!(e.loc.line >= 1, "{e:?}");
    }
}
