"""The operator's command line: `hubot up|demo|record|replay|kb|...`, above the process packages."""
