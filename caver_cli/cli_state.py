"""What the global options of one ``caver`` invocation say, shared by every command."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from caver_cli.config import CaverConfig


@dataclass
class AppState:
    """The global options: config file, ``--set`` overrides, ``--debug``."""

    config_path: Path | None = None
    overrides: list[str] = field(default_factory=list)
    debug: bool = False
    _config: CaverConfig | None = None

    def config(self) -> CaverConfig:
        """The resolved config (loaded once, on first use)."""
        if self._config is None:
            from caver_cli.config import load_config

            self._config = load_config(self.config_path, self.overrides)
        return self._config
