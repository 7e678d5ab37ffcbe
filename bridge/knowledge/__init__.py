"""The knowledge face and the parser: the one door to the knowledge base (``kb``), the
program language read into plain data (``language``), a program checked against its cell
(``cell_check``), and the text helpers they share (``text``)."""
