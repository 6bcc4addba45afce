"""The FE pair-law tables of the shipped designs (npz), packaged as ``reducer.fe_tables`` (setup.py; read by
reducer.fe_law_tables; written by ``python -m fe pairlaw --write``)."""
