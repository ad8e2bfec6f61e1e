//! Renders one capture per named style into `DIR/<style>/` (default `reports/examples/sim`):
//! `cargo run -p hairloop-sim --example render_styles -- [DIR] [STYLE...]`.

use std::path::PathBuf;

fn main() {
    let mut args = std::env::args().skip(1);
    let dir = PathBuf::from(args.next().unwrap_or_else(|| "reports/examples/sim".into()));
    let mut styles: Vec<String> = args.collect();
    if styles.is_empty() {
        styles = ["natural", "part-5-5", "part-7-3"]
            .map(String::from)
            .to_vec();
    }
    for style in styles {
        match hairloop_sim::render_to_dir(&style, 1, &toml::Table::new(), &dir.join(&style)) {
            Ok(files) => println!(
                "{style}: {} files in {}",
                files.len(),
                dir.join(&style).display()
            ),
            Err(e) => {
                eprintln!("{style}: {e}");
                std::process::exit(1);
            }
        }
    }
}
