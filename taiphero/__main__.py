from taiphero.app.cli import entry

entry()
