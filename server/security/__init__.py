"""Who may do what: accounts, browser sessions, CSRF, the control lease, input and path limits.

Modules (each imported where it is used, so importing the package stays cheap):

- :mod:`.accounts`: Accounts: create users, check passwords (argon2id), list users.
- :mod:`.auth`: Browser sessions, roles, CSRF and login rate limiting.
- :mod:`.body_limit`: A cap on request bodies as they stream in, whatever the request declares.
- :mod:`.client_address`: Who is asking: the real peer, or the address a *trusted* reverse proxy forwarded.
- :mod:`.headers`: Security headers on every answer, and the Host check.
- :mod:`.input_limits`: Bounded inputs: JSON depth, finite numbers only, path and query lengths — refused with a …
- :mod:`.lease`: The control lease: one technician holds control of the rig at a time.
- :mod:`.paths`: Safe paths inside the data directory: no request can name a file outside its root.
"""

__all__ = ["accounts", "auth", "body_limit", "client_address", "headers", "input_limits", "lease", "paths"]
