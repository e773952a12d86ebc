//! Every DBC in `dbc/` loads; catalogue facts the rest of the gateway relies on; error reporting
//! of malformed and inconsistent DBC text; decode/encode edge cases (no panics on untrusted frames).

use hodo_gateway::dbc::{Catalogue, Database, DbcError, DecodeError, EncodeError, SignalFilter, BUILTIN_DBC};
use hodo_gateway::frame::{CanId, FdFlags, Frame};
use std::path::Path;

#[test]
fn every_dbc_file_loads() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("dbc");
    let mut n = 0;
    for e in std::fs::read_dir(&dir).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "dbc") {
            let db = Database::load(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            assert!(!db.messages.is_empty(), "{}", p.display());
            n += 1;
        }
    }
    assert_eq!(n, BUILTIN_DBC.len(), "every file in dbc/ is embedded in BUILTIN_DBC");
    let dbs = Database::builtin().unwrap();
    assert_eq!(dbs.len(), 3);
}
