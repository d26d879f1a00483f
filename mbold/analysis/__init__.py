"""Rates with their intervals, paired differences and the verdict rule (``stats``), and a
notebook's sentences beside MBOLD's (``compare``)."""
