"""Tests of the planning layer (LTL, Büchi automata, product, plans)."""
