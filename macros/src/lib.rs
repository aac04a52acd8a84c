//! The code generator of frechet.
extern crate proc_macro;

#[proc_macro]
pub fn potential(input: proc_macro::TokenStream) -> proc_macro::TokenStream {
    let _ = input;
    proc_macro::TokenStream::new()
}
