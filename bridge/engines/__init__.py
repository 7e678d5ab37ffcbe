"""The execution engines: worker processes, local or on Ray (``executor``), what runs in a
worker (``worker``), and the messages between them (``messages``)."""
