//! `--target NAME | --mesh F [--units U] [--up A] [--forward A]`, shared by ig, sal and pack (in progress).
