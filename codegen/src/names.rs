//! Turning model names into Rust identifiers.

/// A lowercase identifier fragment made of `[a-z0-9_]` only (other
/// characters become `_`, uppercase letters are lowered with a `_` before
/// them so `C` and `c` stay distinct).
pub fn ident_fragment(name: &str) -> String {
    let mut s = String::new();
    for ch in name.chars() {
        if ch.is_ascii_lowercase() || ch.is_ascii_digit() || ch == '_' {
            s.push(ch);
        } else if ch.is_ascii_uppercase() {
            s.push('_');
            s.push(ch.to_ascii_lowercase());
        } else {
            s.push('_');
        }
    }
    if s.is_empty() {
        s.push('_');
    }
    s
}

/// An UpperCamelCase type name for a kernel (`phi__c` → `PhiC`); never a
/// keyword, never empty.
pub fn type_name(prefix: &str, name: &str) -> String {
    let mut s = String::from(prefix);
    let mut up = true;
    for ch in name.chars() {
        if ch.is_ascii_alphanumeric() {
            if up {
                s.push(ch.to_ascii_uppercase());
            } else {
                s.push(ch);
            }
            up = false;
        } else {
            up = true;
        }
        if ch.is_ascii_digit() {
            up = true;
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fragments_and_types() {
        assert_eq!(ident_fragment("C"), "_c");
        assert_eq!(ident_fragment("r#x"), "r_x");
        assert_eq!(ident_fragment("type"), "type");
        assert_eq!(ident_fragment(""), "_");
        assert_eq!(type_name("K", "phi__c"), "KPhiC");
        assert_eq!(type_name("K", "path_1"), "KPath1");
    }
}
