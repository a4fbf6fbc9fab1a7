//! Scene tables given as trees (`serde_json::Value`) instead of TOML text:
//! the Python package's dicts. They deserialise into the scene file's own
//! structs, so keys, defaults and checks are the file's; an error names
//! where in the tree it is (`iso[0]: unknown field ...`), since a tree has
//! no lines to point at.

/// `value` as a `T`; the error says where in the tree it failed.
pub fn from_tree<T: serde::de::DeserializeOwned>(value: serde_json::Value) -> Result<T, String> {
    serde_path_to_error::deserialize(value).map_err(|e| {
        let at = e.path().to_string();
        if at == "." || at.is_empty() {
            e.into_inner().to_string()
        } else {
            format!("{at}: {}", e.into_inner())
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, serde::Deserialize, PartialEq)]
    #[serde(deny_unknown_fields)]
    struct Item {
        value: f64,
    }

    #[derive(Debug, serde::Deserialize, PartialEq)]
    #[serde(deny_unknown_fields)]
    struct Top {
        items: Vec<Item>,
    }

    /// An error deep in the tree names its place; a good tree reads back.
    #[test]
    fn errors_name_their_place() {
        let good: Top = from_tree(serde_json::json!({"items": [{"value": 1.5}]})).unwrap();
        assert_eq!(good.items, vec![Item { value: 1.5 }]);
        let e = from_tree::<Top>(serde_json::json!({"items": [{"value": 1}, {"valu": 2}]}))
            .unwrap_err();
        assert!(e.starts_with("items[1].valu: unknown field `valu`"), "{e}");
        let e = from_tree::<Top>(serde_json::json!({"item": []})).unwrap_err();
        assert!(e.contains("unknown field `item`"), "{e}");
    }
}
