"""Records the TCP requests a real libfranka client sends: the golden bytes of franka-fci's tests.

Usage (a venv with pylibfranka==0.21.3 and panda-python==1.1.1):
  python capture.py 127.0.0.4 10 v10-requests.json "$(cat client-v10.py)"
  python capture.py 127.0.0.5 5 v5-requests.json "$(cat client-v5.py)"
It answers Connect, streams idle states, answers every setter with success and Move with
"command not possible", and writes each request's bytes as hex."""
import json, socket, struct, subprocess, sys, threading, time
host, version, out, client = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4]
SIZE = {5: 2373, 10: 1377}[version]
MODE = {5: 2364, 10: 1372}[version]
urdf = open(__import__("pathlib").Path(__file__).resolve().parents[4] / "data/panda/panda_fci.urdf", "rb").read()
s = socket.socket(); s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1); s.bind((host, 1337)); s.listen(1)
p = subprocess.Popen([sys.executable, "-c", client])
c, peer = s.accept()
def recv(n):
    b = b""
    while len(b) < n:
        x = c.recv(n - len(b))
        if not x: raise EOFError
        b += x
    return b
udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM); udp.bind((host, 0))
got = []
stop = False
def stream(port):
    k = 1
    while not stop:
        st = bytearray(SIZE); st[0:8] = struct.pack("<Q", k); st[MODE] = 1
        udp.sendto(bytes(st), (peer[0], port)); k += 1; time.sleep(0.001)
try:
    while True:
        h = recv(12); cmd, cid, size = struct.unpack("<III", h); body = recv(size - 12)
        got.append({"command": cmd, "id": cid, "hex": (h + body).hex()})
        if cmd == 0:
            c.sendall(struct.pack("<IIIBH", 0, cid, 15, 0, version))
            threading.Thread(target=stream, args=(struct.unpack("<HH", body)[1],), daemon=True).start()
        elif version == 10 and cmd == 11:
            c.sendall(struct.pack("<IIIB", cmd, cid, 13 + len(urdf), 0) + urdf)
        elif cmd == 1:
            c.sendall(struct.pack("<IIIB", cmd, cid, 13, 5 if version == 10 else 3))
        else:
            c.sendall(struct.pack("<IIIB", cmd, cid, 13, 0))
except EOFError:
    pass
stop = True
p.wait(timeout=10)
json.dump(got, open(out, "w"), indent=1)
print(len(got), "requests", [g["command"] for g in got])
