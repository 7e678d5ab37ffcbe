"""The execution engines: the executor (``executor``) starting workers on the local engine
(``local``) or on Ray (``ray_engine``), what runs in a worker (``worker``), and the messages
between them (``messages``)."""
