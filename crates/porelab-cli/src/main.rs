//! The `porelab` command (see the library for the subcommands).

fn main() {
    porelab_cli::main()
}
