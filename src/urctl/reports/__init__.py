"""Run folders, JSON Lines logs, report files and plots (the user-facing layer)."""
