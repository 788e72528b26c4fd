//! Rebuilds the server when a migration is added or changed: `sqlx::migrate!` embeds
//! `../migrations` and `../migrations/postgres` at compile time, and without this cargo would not
//! notice a new file there (an old binary would then start without the new table).
fn main() {
    println!("cargo:rerun-if-changed=../migrations");
}
