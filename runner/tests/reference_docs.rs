//! experiments/README.md carries the reference of every option, generated from the code:
//! it must equal what the code says now.

use hairloop::pipeline::reference_markdown;
use hairloop::registry::Registry;
use std::path::Path;

#[test]
fn experiments_readme_documents_every_option() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../experiments/README.md");
    let text = std::fs::read_to_string(&path).unwrap();
    let (begin, end) = ("<!-- reference:begin -->\n", "<!-- reference:end -->");
    let start = text.find(begin).expect("begin marker") + begin.len();
    let stop = text.find(end).expect("end marker");
    let expected = reference_markdown(&Registry::builtin());
    if text[start..stop] != expected {
        if std::env::var_os("HAIRLOOP_BLESS").is_some() {
            let fixed = format!("{}{expected}{}", &text[..start], &text[stop..]);
            std::fs::write(&path, fixed).unwrap();
            return;
        }
        panic!("experiments/README.md is out of date with the code: run `HAIRLOOP_BLESS=1 cargo test -p hairloop --test reference_docs`");
    }
}
