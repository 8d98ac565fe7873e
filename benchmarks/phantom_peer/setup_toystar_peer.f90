!-------------------------------------------------------------------------!
! toystar's setup for the Phantom peer row (benchmarks/phantom_peer.py).  !
! Written for toystar, not part of Phantom: it is copied into a scratch   !
! copy of a Phantom tree the user names, and built there.                 !
!-------------------------------------------------------------------------!
module setup
!
! The toy star from toystar's own particle file: x y z vx vy vz m per line
! (lines that are blank or start with '#' skipped), all masses equal.
! The run's values come from toystar_peer.setup in the working folder,
! written by phantom_peer.py, one per line:
!   the particle file; K; gamma; hfact; nu; dt; t_end
! and set the options the .in file is then written with: P = K rho^gamma
! (ieos = 2), the toy star's external force (iexternalforce = 6, whose
! strength lambda the build's change reads from TOYSTAR_LAMBDA), damping
! a = -nu v (idamp = 1), no artificial viscosity, a fixed step
! dtmax = dt (C_cour = C_force = 1 never bind at the sheet's dt) and one
! dump at the end.
!
 implicit none
 public :: setpart

 private

contains

subroutine setpart(id,npart,npartoftype,xyzh,massoftype,vxyzu,polyk,gamma,hfact,time,fileprefix)
 use part,        only:igas
 use io,          only:fatal
 use options,     only:ieos,iexternalforce,idamp,alpha,alphamax,beta,nfulldump
 use damping,     only:damp
 use timestep,    only:dtmax,tmax,C_cour,C_force
 use io_control,  only:nout
 integer,           intent(in)    :: id
 integer,           intent(inout) :: npart
 integer,           intent(out)   :: npartoftype(:)
 real,              intent(out)   :: xyzh(:,:)
 real,              intent(out)   :: massoftype(:)
 real,              intent(out)   :: polyk,gamma,hfact
 real,              intent(inout) :: time
 character(len=20), intent(in)    :: fileprefix
 real,              intent(out)   :: vxyzu(:,:)
 integer, parameter :: iunit = 41
 character(len=1024) :: particles, line
 real :: row(7), nu, dt, t_end, mass, volume
 integer :: ios, n

 open(unit=iunit,file='toystar_peer.setup',status='old',action='read',iostat=ios)
 if (ios /= 0) call fatal('setup','cannot open toystar_peer.setup')
 read(iunit,'(a)') particles
 read(iunit,*) polyk
 read(iunit,*) gamma
 read(iunit,*) hfact
 read(iunit,*) nu
 read(iunit,*) dt
 read(iunit,*) t_end
 close(iunit)

 open(unit=iunit,file=trim(particles),status='old',action='read',iostat=ios)
 if (ios /= 0) call fatal('setup','cannot open the particle file '//trim(particles))
 n = 0
 mass = 0.
 do
    read(iunit,'(a)',iostat=ios) line
    if (ios /= 0) exit
    line = adjustl(line)
    if (len_trim(line) == 0 .or. line(1:1) == '#') cycle
    read(line,*,iostat=ios) row
    if (ios /= 0) call fatal('setup','a line of the particle file is not x y z vx vy vz m: '//trim(line))
    n = n + 1
    if (n > size(xyzh,2)) call fatal('setup','more particles than allocated (--maxp)')
    if (n == 1) mass = row(7)
    ! Phantom keeps one mass per particle type
    if (abs(row(7) - mass) > 1.e-12*mass) call fatal('setup','the particles do not all have the same mass')
    xyzh(1:3,n)  = row(1:3)
    vxyzu(1:3,n) = row(4:6)
 enddo
 close(iunit)
 if (n == 0) call fatal('setup','no particles in '//trim(particles))

 npart = n
 npartoftype(:) = 0
 npartoftype(igas) = n
 massoftype(:) = 0.
 massoftype(igas) = mass
 ! a first guess from the mean density inside the largest radius; the run solves for h
 volume = 4./3.*3.141592653589793*maxval(sum(xyzh(1:3,1:n)**2,dim=1))**1.5
 xyzh(4,1:n) = hfact*(volume/n)**(1./3.)
 time = 0.

 ieos = 2
 iexternalforce = 6
 idamp = 1
 damp = nu
 alpha = 0.
 alphamax = 0.
 beta = 0.
 dtmax = dt
 tmax = t_end
 C_cour = 1.
 C_force = 1.
 nout = max(1,nint(t_end/dt))
 nfulldump = 1

end subroutine setpart

end module setup
