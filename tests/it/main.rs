//! The one integration-test binary of scanplan (one binary: each relinks the stack).
//! Each stage has its own module here.
mod cover;
