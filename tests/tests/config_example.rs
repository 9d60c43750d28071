//! docs/serocs.toml is the documented default: it must parse into exactly
//! `RunConfig::default()`, and hold every key (so no default goes undocumented).

use serocs_bridge::config::RunConfig;

#[test]
fn the_annotated_example_is_the_default() {
    let path = serocs_tests::workspace_root().join("docs/serocs.toml");
    let loaded = RunConfig::load(&path).unwrap();
    assert_eq!(loaded, RunConfig::default());
}

#[test]
fn the_annotated_example_lists_every_key() {
    let path = serocs_tests::workspace_root().join("docs/serocs.toml");
    let text = std::fs::read_to_string(path).unwrap();
    let in_doc: toml::Table = toml::from_str(&text).unwrap();
    let defaults = toml::Table::try_from(RunConfig::default()).unwrap();
    for (section, fields) in &defaults {
        let fields = fields.as_table().unwrap();
        let doc = in_doc
            .get(section)
            .and_then(|v| v.as_table())
            .unwrap_or_else(|| panic!("docs/serocs.toml lacks [{section}]"));
        for key in fields.keys() {
            assert!(
                doc.contains_key(key),
                "docs/serocs.toml lacks {section}.{key}"
            );
        }
    }
}
