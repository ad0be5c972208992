import os
from pathlib import Path

from tankside.sessions.products.map_cache import MAPS_DIR, cached_map, map_key, store_map


def test_a_map_is_served_from_the_cache_until_its_products_change(tmp_path: Path) -> None:
    products = tmp_path / "PRODUCTS.nc"
    products.write_bytes(b"first analysis")
    key = map_key("amplitude", [products])
    assert cached_map(tmp_path, "amplitude", key) is None  # nothing drawn yet
    store_map(tmp_path, "amplitude", key, b"\x89PNG one")
    assert cached_map(tmp_path, "amplitude", key) == b"\x89PNG one"
    assert map_key("phase", [products]) != key  # one figure per kind
    st = products.stat()
    products.write_bytes(b"second analysis")  # reprocessed: new size and mtime
    os.utime(products, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))
    key2 = map_key("amplitude", [products])
    assert key2 != key and cached_map(tmp_path, "amplitude", key2) is None  # a stale figure is never served
    store_map(tmp_path, "amplitude", key2, b"\x89PNG two")
    assert cached_map(tmp_path, "amplitude", key2) == b"\x89PNG two"
    assert sorted(p.name for p in (tmp_path / MAPS_DIR).iterdir()) == [f"amplitude-{key2}.png"]  # old one gone


def test_the_rao_key_follows_the_reference_run(tmp_path: Path) -> None:
    own, ref = tmp_path / "a.nc", tmp_path / "b.nc"
    own.write_bytes(b"run")
    without = map_key("rao", [own, ref])  # reference not analysed yet
    ref.write_bytes(b"reference")
    assert map_key("rao", [own, ref]) != without


def test_a_read_only_run_folder_only_loses_the_cache(tmp_path: Path) -> None:
    (tmp_path / MAPS_DIR).write_text("a file where the folder would go")
    store_map(tmp_path, "xtz", "0123456789abcdef", b"png")  # no exception
    assert cached_map(tmp_path, "xtz", "0123456789abcdef") is None
