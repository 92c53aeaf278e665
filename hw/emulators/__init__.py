"""Emulators of robot controllers for tests and dry runs; they listen on 127.0.0.1 or a pty only."""
