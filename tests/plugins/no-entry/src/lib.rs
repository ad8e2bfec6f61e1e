//! A shared library without the hairloop entry symbol.

#[unsafe(no_mangle)]
pub extern "C" fn not_a_hairloop_plugin() -> u32 {
    7
}
