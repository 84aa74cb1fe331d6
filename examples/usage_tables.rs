//! Makes the option tables of docs/usage.md anew from the command line's own definition (the
//! one `simrun --help` reads, with every range from `limits`), so that the page cannot say
//! other than the binary does. `tests/docs.rs` fails when the page is out of date.
//!
//! `cargo run --release --example usage_tables` prints the page as it should be;
//! `cargo run --release --example usage_tables -- --write` writes it.

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let page = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/usage.md");
    let text = std::fs::read_to_string(&page)?;
    let made = simrun::cli::manual::with_option_tables(&text)?;
    match std::env::args().nth(1).as_deref() {
        Some("--write") => {
            let scratch = page.with_extension("md.new");
            std::fs::write(&scratch, &made)?;
            std::fs::rename(&scratch, &page)?;
            eprintln!("{}: written", page.display());
        }
        Some(other) => return Err(format!("unknown argument {other:?} (--write, or none)").into()),
        None => print!("{made}"),
    }
    Ok(())
}
