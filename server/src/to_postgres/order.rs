//! The order to fill tables in so that every foreign key finds its row: the target's own
//! constraints (those PostgreSQL enforces while the copy runs), sorted so each table comes after
//! the tables it references.
use std::collections::{BTreeMap, BTreeSet};

use anyhow::Context;
use sqlx::PgConnection;

/// (table, table it references) for every foreign key of the current schema.
pub async fn references(conn: &mut PgConnection) -> anyhow::Result<Vec<(String, String)>> {
    sqlx::query_as(
        "SELECT t.relname::text, r.relname::text FROM pg_constraint c \
         JOIN pg_class t ON t.oid = c.conrelid JOIN pg_class r ON r.oid = c.confrelid \
         JOIN pg_namespace n ON n.oid = t.relnamespace \
         WHERE c.contype = 'f' AND n.nspname = current_schema()",
    )
    .fetch_all(conn)
    .await
    .context("reading the PostgreSQL foreign keys")
}

/// `tables` with every table after the tables it references (alphabetical where the keys leave
/// a choice, so the order is the same every run). A table referencing itself is its own
/// business (its rows would need an order of their own; none does); a cycle between tables
/// cannot be filled by inserts alone and is refused, naming its tables.
pub fn fill_order<'a>(
    tables: impl IntoIterator<Item = &'a str>,
    references: &[(String, String)],
) -> anyhow::Result<Vec<String>> {
    let tables: BTreeSet<&str> = tables.into_iter().collect();
    let mut waits_for: BTreeMap<&str, BTreeSet<&str>> =
        tables.iter().map(|t| (*t, BTreeSet::new())).collect();
    for (from, to) in references {
        if from != to
            && tables.contains(to.as_str())
            && let Some(w) = waits_for.get_mut(from.as_str())
        {
            w.insert(to.as_str());
        }
    }
    let mut order = Vec::with_capacity(tables.len());
    while !waits_for.is_empty() {
        let ready: Vec<&str> = waits_for
            .iter()
            .filter(|(_, w)| w.is_empty())
            .map(|(t, _)| *t)
            .collect();
        anyhow::ensure!(
            !ready.is_empty(),
            "the foreign keys of tables {} form a cycle",
            waits_for.keys().copied().collect::<Vec<_>>().join(", ")
        );
        for t in ready {
            waits_for.remove(t);
            for w in waits_for.values_mut() {
                w.remove(t);
            }
            order.push(t.to_owned());
        }
    }
    Ok(order)
}

#[cfg(test)]
mod tests {
    use super::fill_order;

    fn refs(pairs: &[(&str, &str)]) -> Vec<(String, String)> {
        pairs
            .iter()
            .map(|(a, b)| ((*a).to_owned(), (*b).to_owned()))
            .collect()
    }

    #[test]
    fn every_table_comes_after_the_tables_it_references() {
        let keys = refs(&[
            ("session_logs", "robots"),
            ("session_logs", "goals"),
            ("robots", "patients"),
            ("goals", "patients"),
            ("goals", "advice_sets"),
            ("advice_sets", "users"),
            ("users", "users"),
            ("audit_log", "elsewhere"),
        ]);
        let tables = [
            "session_logs",
            "robots",
            "goals",
            "patients",
            "advice_sets",
            "users",
            "audit_log",
        ];
        let order = fill_order(tables, &keys).unwrap();
        let at = |t: &str| order.iter().position(|o| o == t).unwrap();
        assert_eq!(order.len(), tables.len());
        for (from, to) in &keys {
            if from != to && tables.contains(&to.as_str()) {
                assert!(at(from) > at(to), "{from} after {to}: {order:?}");
            }
        }
    }

    #[test]
    fn a_cycle_is_refused_naming_its_tables() {
        let keys = refs(&[("a", "b"), ("b", "a"), ("c", "a")]);
        let err = fill_order(["a", "b", "c", "d"], &keys)
            .unwrap_err()
            .to_string();
        assert!(err.contains("a, b, c"), "{err}");
        assert!(!err.contains('d'), "{err}");
    }
}
