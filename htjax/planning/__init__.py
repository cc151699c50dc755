"""The planning layer: LTL, Büchi automata, product with the navigation map, graph search.

NumPy and networkx only: nothing in this package imports jax.
"""
