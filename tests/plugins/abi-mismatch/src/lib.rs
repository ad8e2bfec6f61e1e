//! A library claiming another ABI version (as one built against a future hairloop-api would).

use hairloop_api::abi::PluginLibrary;

#[unsafe(no_mangle)]
pub extern "C" fn hairloop_plugin_entry() -> *const PluginLibrary {
    Box::leak(Box::new(PluginLibrary {
        abi_version: 999,
        table_size: 8,
        count: 0,
        tables: std::ptr::null(),
    }))
}
