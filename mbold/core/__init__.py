"""The core every layer uses: settings checked by their config dataclasses (``settings``)
and the cache of artifacts named by what they depend on (``cache``)."""
