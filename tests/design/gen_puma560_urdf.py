# Writes tests/design/puma560.urdf (run: python3 tests/design/gen_puma560_urdf.py > tests/design/puma560.urdf).
# Generates tests/design/puma560.urdf from the modified-DH PUMA 560 (puma560.json numbers) with
# URDF link frames deliberately NOT equal to the DH frames: extra rotations per link, offsets
# along the joint axes, rotated inertial frames, a fixed pedestal and a fixed off-path sensor.
import math
def mm(A,B): return [[sum(A[i][k]*B[k][j] for k in range(3)) for j in range(3)] for i in range(3)]
def mv(A,v): return [sum(A[i][k]*v[k] for k in range(3)) for i in range(3)]
def tr(A): return [[A[j][i] for j in range(3)] for i in range(3)]
def add(a,b): return [a[i]+b[i] for i in range(3)]
def sub(a,b): return [a[i]-b[i] for i in range(3)]
def sc(k,a): return [k*x for x in a]
def rx(t): c,s=math.cos(t),math.sin(t); return [[1,0,0],[0,c,-s],[0,s,c]]
def ry(t): c,s=math.cos(t),math.sin(t); return [[c,0,s],[0,1,0],[-s,0,c]]
def rz(t): c,s=math.cos(t),math.sin(t); return [[c,-s,0],[s,c,0],[0,0,1]]
def rpy_to(r,p,y): return mm(rz(y),mm(ry(p),rx(r)))
def to_rpy(R):
    c = math.hypot(R[0][0], R[1][0])
    p = math.atan2(-R[2][0], c)
    if c < 1e-9:  # gimbal lock: yaw = 0, roll from the first two rows
        y = 0.0
        r = math.atan2(R[0][1], R[1][1]) if R[2][0] < 0 else math.atan2(-R[0][1], R[1][1])
    else:
        r = math.atan2(R[2][1], R[2][2]); y = math.atan2(R[1][0], R[0][0])
    B = rpy_to(r, p, y)
    assert max(abs(B[i][j]-R[i][j]) for i in range(3) for j in range(3)) < 1e-15, (R, B)
    return r,p,y
def f(x): return repr(float(x))
deg=math.pi/180
alpha=[0,-90*deg,0,90*deg,-90*deg,90*deg]; a=[0,0,0.4318,-0.0203,0,0]; d=[0,0.2435,-0.0934,0.4331,0,0]
mass=[1.0,17.4,4.8,0.82,0.34,0.09]
com=[[0,0,0],[0.068,0.006,-0.016],[0,-0.070,0.014],[0,0,-0.019],[0,0,0],[0,0,0.032]]
inert=[[0.35,0.35,0.35],[0.13,0.524,0.539],[0.066,0.0125,0.066],[1.8e-3,1.8e-3,1.3e-3],[0.3e-3,0.3e-3,0.4e-3],[0.15e-3,0.15e-3,0.04e-3]]
lo=[-160,-225,-45,-110,-100,-266]; hi=[160,45,225,170,100,266]
vel=[2.0,2.0,2.0,4.0,4.0,4.0]; eff=[97.6,186.4,89.4,24.2,20.1,21.3]
# DH frames in the base (= DH frame 0) at q = 0.
R=[[1,0,0],[0,1,0],[0,0,1]]; o=[0,0,0]; F=[]
for i in range(6):
    o = add(o, mv(R,[a[i],0,0]))
    R = mm(R, rx(alpha[i]))
    o = add(o, mv(R,[0,0,d[i]]))
    F.append((R,o))
# URDF link frame i = DH frame i, moved along the axis by t_i and rotated by E_i.
E=[rx(-90*deg), ry(90*deg), mm(rz(0.7),rx(math.pi)), rpy_to(0.3,-0.4,1.1), rz(-90*deg), mm(ry(-90*deg),rz(0.25))]
t=[0.1,-0.05,0.02,0.0,0.03,-0.01]
# The axis must stay +z_DH: with E_i = Rot_x(pi) z_DH is -z_L, written as axis 0 0 -1 .
L=[]
for i in range(6):
    Ri,oi=F[i]
    L.append((mm(Ri,E[i]), add(oi, sc(t[i], [Ri[0][2],Ri[1][2],Ri[2][2]]))))
# Inertial frames: rotated by C_i relative to the link frame, origin at the COM.
C=[rz(0.2), rpy_to(0.1,0.2,0.3), rx(0.5), ry(-0.3), rpy_to(-1.0,0.4,2.0), rz(1.3)]
# Pedestal: base_link -> fixed -> pedestal; joint 1's parent is the pedestal.
Pp = rpy_to(0,0,0.4); op=[0.0,0.0,0.12]
out=[]
w=out.append
w('<?xml version="1.0"?>')
w('<!-- PUMA 560 (Armstrong, Khatib, Burdick 1986 via Corke RTB mdl_puma560akb.m), generated from the')
w('     modified-DH description of host_sim/design/robots/puma560.json with URDF link frames that are NOT')
w('     the DH frames (rotated, shifted along the axes, rotated inertial frames), a fixed pedestal between')
w('     base_link and joint 1 and a fixed massless sensor frame off the chain. Drives are not in URDF. -->')
w('<robot name="puma560_urdf">')
w('  <link name="base_link"/>')
w('  <link name="pedestal"><inertial><origin xyz="0 0 0.05" rpy="0 0 0"/><mass value="20"/>'
  '<inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>')
w('  <joint name="pedestal_fixed" type="fixed"><parent link="base_link"/><child link="pedestal"/>'
  '<origin xyz="%s %s %s" rpy="%s %s %s"/></joint>' % (f(op[0]),f(op[1]),f(op[2]),*map(f,to_rpy(Pp))))
parents=[(Pp,op)]+L[:5]
pnames=['pedestal']+['link%d'%(i+1) for i in range(5)]
for i in range(6):
    RL,oL=L[i]; Ri,oi=F[i]
    Rp,opar=parents[i]
    Rrel=mm(tr(Rp),RL); prel=mv(tr(Rp),sub(oL,opar))
    zdh=[Ri[0][2],Ri[1][2],Ri[2][2]]
    axis=mv(tr(RL),zdh)
    axis=[0.0 if abs(x)<1e-12 else round(x) if abs(abs(x)-1)<1e-12 else x for x in axis]
    cw=add(oi,mv(Ri,com[i]))
    RC=mm(RL,C[i])
    Idh=[[inert[i][0],0,0],[0,inert[i][1],0],[0,0,inert[i][2]]]
    Iw=mm(Ri,mm(Idh,tr(Ri)))
    Ic=mm(tr(RC),mm(Iw,RC))
    cl=mv(tr(RL),sub(cw,oL))
    n='link%d'%(i+1)
    w('  <link name="%s">' % n)
    w('    <inertial><origin xyz="%s %s %s" rpy="%s %s %s"/><mass value="%s"/>' % (*map(f,cl),*map(f,to_rpy(C[i])),f(mass[i])))
    w('      <inertia ixx="%s" ixy="%s" ixz="%s" iyy="%s" iyz="%s" izz="%s"/></inertial>' % (f(Ic[0][0]),f(Ic[0][1]),f(Ic[0][2]),f(Ic[1][1]),f(Ic[1][2]),f(Ic[2][2])))
    w('  </link>')
    w('  <joint name="joint%d" type="revolute"><parent link="%s"/><child link="%s"/>' % (i+1,pnames[i],n))
    w('    <origin xyz="%s %s %s" rpy="%s %s %s"/><axis xyz="%s %s %s"/>' % (*map(f,prel),*map(f,to_rpy(Rrel)),*map(f,axis)))
    w('    <limit lower="%s" upper="%s" effort="%s" velocity="%s"/></joint>' % (f(lo[i]*deg),f(hi[i]*deg),f(eff[i]),f(vel[i])))
w('  <link name="wrist_camera"/>')
w('  <joint name="camera_fixed" type="fixed"><parent link="link4"/><child link="wrist_camera"/>'
  '<origin xyz="0.05 0 0.02" rpy="0 0.5 0"/></joint>')
w('  <link name="tool0"/>')
w('  <joint name="flange" type="fixed"><parent link="link6"/><child link="tool0"/>'
  '<origin xyz="0 0 0.056" rpy="0 0 0"/></joint>')
w('</robot>')
print('\n'.join(out))
