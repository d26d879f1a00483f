"""What is built from the records: the tables (``tables``), the benchmarks' tables
(``bench``) and the replay of one episode (``explore``)."""
