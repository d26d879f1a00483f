"""make lab: JupyterLab from the lock, percent notebooks opened by jupytext, kernels in the root."""
import json

from mbold import lab


def test_lab_settings_open_python_files_as_notebooks_and_kernels_in_the_root(tmp_path, monkeypatch):
    import jupyterlab  # noqa: F401  the lab extra is in the lock
    import jupyterlab_jupytext  # noqa: F401  jupytext's server extension and viewer
    from jupyter_client.manager import start_new_kernel

    env = lab.prepare(tmp_path)
    overrides = json.loads((tmp_path / "share/jupyter/lab/settings/overrides.json").read_text())
    assert overrides["@jupyterlab/docmanager-extension:plugin"]["defaultViewers"]["python"] == "Jupytext Notebook"
    for k, v in env.items():
        monkeypatch.setenv(k, v)
    km, kc = start_new_kernel(kernel_name="python3", cwd=str(lab.ROOT / "notebooks"))
    try:
        kc.execute("import os; print(os.getcwd())")
        while True:
            msg = kc.get_iopub_msg(timeout=60)
            if msg["msg_type"] == "stream":
                break
        assert msg["content"]["text"].strip() == str(lab.ROOT)
    finally:
        km.shutdown_kernel(now=True)
