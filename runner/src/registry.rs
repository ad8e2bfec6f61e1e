//! The stage registry: every implementation by stage kind and name.
//!
//! Built-in plugins are registered here from their crates' `plugins()` functions; a dynamically
//! loaded plugin registers the same `hairloop_api::Plugin` value through [`Registry::add`].

use hairloop_api::{Plugin, StageKind};
use std::fmt::Write;

#[derive(Clone, Debug, Default)]
pub struct Registry {
    plugins: Vec<Plugin>,
}

impl Registry {
    /// An empty registry (tests add their own doubles).
    pub fn empty() -> Self {
        Registry::default()
    }

    /// Every built-in implementation.
    pub fn builtin() -> Self {
        let mut r = Registry::empty();
        for p in crate::builtin::plugins() {
            r.add(p).expect("built-in plugin names are unique");
        }
        r
    }

    /// Registers a plugin; a second one with the same kind and name is refused.
    pub fn add(&mut self, plugin: Plugin) -> Result<(), String> {
        let (kind, name) = (plugin.info.kind, plugin.info.name.clone());
        if plugin.factory.kind() != kind {
            return Err(format!(
                "plugin `{name}` says it is a {kind} but provides a {}",
                plugin.factory.kind()
            ));
        }
        if self.get(kind, &name).is_some() {
            return Err(format!("a {kind} named `{name}` is already registered"));
        }
        self.plugins.push(plugin);
        Ok(())
    }

    pub fn get(&self, kind: StageKind, name: &str) -> Option<&Plugin> {
        self.plugins
            .iter()
            .find(|p| p.info.kind == kind && p.info.name == name)
    }

    /// The names registered for a kind, sorted.
    pub fn names(&self, kind: StageKind) -> Vec<&str> {
        let mut names: Vec<&str> = self
            .plugins
            .iter()
            .filter(|p| p.info.kind == kind)
            .map(|p| p.info.name.as_str())
            .collect();
        names.sort_unstable();
        names
    }

    /// The plugin, or a message listing what exists and suggesting the nearest name.
    pub fn find(&self, kind: StageKind, name: &str) -> Result<&Plugin, String> {
        if let Some(p) = self.get(kind, name) {
            return Ok(p);
        }
        let names = self.names(kind);
        let mut msg = format!("unknown {kind} `{name}`");
        let nearest = names
            .iter()
            .map(|n| (strsim::damerau_levenshtein(name, n), *n))
            .filter(|(d, n)| *d <= 2.max(n.len() / 3))
            .min();
        if let Some((_, n)) = nearest {
            write!(msg, "; did you mean `{n}`?").unwrap();
        }
        if names.is_empty() {
            write!(msg, " (no {kind} is registered)").unwrap();
        } else {
            write!(msg, " (registered: {})", names.join(", ")).unwrap();
        }
        Err(msg)
    }

    pub fn plugins(&self) -> &[Plugin] {
        &self.plugins
    }

    /// The plugins of one kind, by name.
    fn of_kind(&self, kind: StageKind) -> Vec<&Plugin> {
        let mut plugins: Vec<&Plugin> = self
            .plugins
            .iter()
            .filter(|p| p.info.kind == kind)
            .collect();
        plugins.sort_by(|a, b| a.info.name.cmp(&b.info.name));
        plugins
    }

    /// The text of `hairloop list`: each kind, each implementation, its options.
    pub fn describe(&self) -> String {
        let mut out = String::new();
        for kind in StageKind::ALL {
            writeln!(out, "{kind}:").unwrap();
            let plugins = self.of_kind(kind);
            if plugins.is_empty() {
                writeln!(out, "  (none)").unwrap();
            }
            for p in plugins {
                writeln!(
                    out,
                    "  {:<14} {} (v{})",
                    p.info.name, p.info.description, p.info.version
                )
                .unwrap();
                for o in &p.info.options {
                    writeln!(out, "      {:<22} = {:<12} {}", o.key, o.default, o.doc).unwrap();
                }
            }
        }
        out
    }
}

/// Markdown tables of option docs, under `### title` headings: the generated part of
/// experiments/README.md (`hairloop list --markdown`).
pub fn markdown_section(
    title: &str,
    description: &str,
    options: &[hairloop_api::OptionDoc],
) -> String {
    let mut out = format!("### {title}\n\n");
    if !description.is_empty() {
        out.push_str(description);
        out.push_str("\n\n");
    }
    if options.is_empty() {
        out.push_str("No options.\n\n");
        return out;
    }
    out.push_str("| key | default | meaning |\n|---|---|---|\n");
    for o in options {
        let esc = |s: &str| s.replace('|', "\\|");
        writeln!(
            out,
            "| `{}` | `{}` | {} |",
            esc(&o.key),
            esc(&o.default),
            esc(&o.doc)
        )
        .unwrap();
    }
    out.push('\n');
    out
}

impl Registry {
    /// Every implementation's options, kind by kind, as markdown.
    pub fn markdown(&self) -> String {
        let mut out = String::new();
        for kind in StageKind::ALL {
            let plugins = self.of_kind(kind);
            for p in plugins {
                out.push_str(&markdown_section(
                    &format!("{kind} `{}`", p.info.name),
                    &p.info.description,
                    &p.info.options,
                ));
            }
        }
        out
    }
}

macro_rules! builders {
    ($($method:ident: $variant:ident => $trait:ident,)*) => {
        impl Registry {
            $(
                /// Builds this stage from its registered name and options.
                pub fn $method(
                    &self,
                    name: &str,
                    options: &toml::Table,
                    ctx: &hairloop_api::StageContext,
                ) -> Result<Box<dyn hairloop_api::$trait>, hairloop_api::StageError> {
                    let kind = StageKind::$variant;
                    let plugin = self.find(kind, name).map_err(hairloop_api::StageError::Input)?;
                    match &plugin.factory {
                        hairloop_api::Factory::$variant(make) => make(options, ctx),
                        _ => unreachable!("Registry::add checks that a plugin's factory is of its kind"),
                    }
                }
            )*
        }
    };
}

builders! {
    world: World => World,
    segmenter: Segmenter => Segmenter,
    aligner: Aligner => Aligner,
    orientation: Orientation => OrientationExtractor,
    selector: Selector => StrandSelector,
    arm: Arm => Arm,
}
