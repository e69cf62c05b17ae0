"""Maintainer tools on top of every layer: the README's firmware tables, the static analysis gate."""
