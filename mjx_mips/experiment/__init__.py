"""Experiments: typed settings (config), running and resuming them on disk (runner), the command
line (cli). The only part of mjx_mips that reads or writes files."""
