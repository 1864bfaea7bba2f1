//! `rpsa`: the command line of rpsa-rl (the library's [`rpsa_rl::main_with_args`]).

use std::process::ExitCode;

fn main() -> ExitCode {
    ExitCode::from(rpsa_rl::main_with_args(std::env::args_os()))
}
