"""Browser views of episodes through Meshcat: a static playback file and a live viewer.

``write_playback(record, path)`` writes one self-contained ``playback.html``;
``crowdsim.render.live.LiveViewer`` streams a running episode to a local Meshcat server.
"""

from crowdsim.render.playback import write_playback

__all__ = ["write_playback"]
