//! The macro's diagnostics (one compile-fail case a file, `.stderr` checked in, each pointing
//! at the offending tokens) and programs that must compile and run (built-ins and custom
//! potentials over several dimensions and both precisions).

#[test]
fn ui() {
    let t = trybuild::TestCases::new();
    t.compile_fail("tests/ui/*.rs");
    t.pass("tests/pass/*.rs");
}
