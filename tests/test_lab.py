"""make lab: JupyterLab from the lock, percent notebooks opened by jupytext, kernels in
the root, the settings in the checkout and not in the shared environment."""
import json
import sys
from pathlib import Path

from mbold.study import lab


def test_lab_settings_belong_to_the_checkout_open_python_files_as_notebooks_and_kernels_in_the_root(
        tmp_path, monkeypatch):
    import jupyterlab  # noqa: F401  the lab extra is in the lock
    import jupyterlab_jupytext  # noqa: F401  jupytext's server extension and viewer
    from jupyter_client.manager import start_new_kernel
    from jupyterlab.commands import get_user_settings_dir

    checkout = tmp_path / "checkout"
    checkout.mkdir()
    prefix_before = sorted(p for p in (Path(sys.prefix) / "share").rglob("*"))
    env = lab.prepare(checkout)
    assert all(v.startswith(str(checkout / ".lab")) for v in env.values())
    assert sorted(p for p in (Path(sys.prefix) / "share").rglob("*")) == prefix_before
    for k, v in env.items():
        monkeypatch.setenv(k, v)
    viewer = json.loads((Path(get_user_settings_dir())
                         / "@jupyterlab/docmanager-extension/plugin.jupyterlab-settings").read_text())
    assert viewer["defaultViewers"]["python"] == "Jupytext Notebook"
    km, kc = start_new_kernel(kernel_name="python3", cwd=str(lab.ROOT / "notebooks"))
    try:
        kc.execute("import os; print(os.getcwd())")
        while True:
            msg = kc.get_iopub_msg(timeout=60)
            if msg["msg_type"] == "stream":
                break
        assert msg["content"]["text"].strip() == str(checkout.resolve())
    finally:
        km.shutdown_kernel(now=True)
