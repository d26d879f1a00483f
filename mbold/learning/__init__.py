"""A.1's networks (``nets``) and the one training loop every learned model shares
(``train``)."""
