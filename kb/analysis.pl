:- module(kb_analysis,
          [ check/3,                % +Decls:list(dict), +Instrs:list(dict), -Result:dict
            intended/2,             % +Run, -Intended:dict
            meant/2,                % +Run, -Meant:dict
            walk/4,                 % +Decls, +Instrs, +Readings:dict, -Steps:list(dict)
            coverage/4,             % +Decls, +Instrs, +Strikes, -Report:list(dict)
            part_kinds/3,           % +Decls, +Instrs, -Kinds:list(list)
            places/2,               % +Decls, -Places:list(dict)
            scratch_world/4         % +Kind, +Decls, -Run, :Goal
          ]).
:- use_module(ops, [op(_, _, _)]).
:- use_module(library(lists), [member/2, append/3, reverse/2, list_to_set/2]).
:- use_module(library(aggregate), [aggregate_all/3]).
:- use_module(library(apply), [maplist/2, maplist/3, exclude/3, include/3, foldl/4]).
:- use_module(library(pairs), [pairs_values/2]).
:- use_module(library(error), [must_be/2]).
:- use_module(world, [declare_world/2, forget_world/1, with_model/3, position/2, part_name/3,
                       slot_position/3]).
:- use_module(models, [model/3, apply_postcondition/5, fact_text/2, effect_fact/3]).
:- use_module(rulebase, [recovery_rule_for/5]).
:- use_module(language, [program_terms/4, check_program/3, instruction_text/2]).
:- use_module(shapes, [finite/1]).
:- use_module(verdict, [meant/3]).
:- use_module(rules, []).
:- use_module(compound, [primitive_parts/4, instruction_kind/2]).
:- use_module(run_state, [start_run/5, end_run/1, run_instruction/3]).

:- meta_predicate scratch_world(+, +, -, 0).

/** <module> What a program does, worked out from the knowledge alone

What the program means (intended/2, meant/2, for a run as it starts) and
what may be known of it before any run: its errors and the kind of each
instruction (check/3), what it does to the parts (walk/4), its knowledge
gaps (coverage/4), what the parts of its compound instructions do
(part_kinds/3) and where the places it declares are (places/2). Those made
before a run follow the program in a world of their own (a scratch run,
scratch_world/4), forgotten when done.
*/

%!  check(+Decls:list(dict), +Instrs:list(dict), -Result:dict) is det.
%
%   Result has `errors` (each with `line` and `message`), `instructions`,
%   the program as the knowledge base reads it, and `kinds`, what each
%   instruction does (`move`, `hand`, or `compound`).
check(DeclDicts, InstrDicts,
      _{errors: Errors, instructions: Texts, kinds: Kinds, places: Places}) :-
    program_terms(DeclDicts, InstrDicts, Decls, Instrs),
    check_program(Decls, Instrs, Errors0),
    findall(E, ( member(Line-D, Decls), D \= robot(_), once(name_clash(Decls, Line, D, E)) ),
            Clashes),
    append(Clashes, Errors0, Errors1),
    sort(line, @=<, Errors1, Errors),
    findall(T, ( member(_-I, Instrs), instruction_text(I, T) ), Texts),
    findall(K, ( member(_-I, Instrs), instruction_kind(I, K) ), Kinds),
    (   Errors == [] -> places(DeclDicts, Places) ; Places = [] ).

% name_clash(+Decls, +Line, +Decl, -Error): a name that would stand for two
% things (part_name/3 names the parts in the feeders): a place named as a
% part the feeders hold is, or a PART named as another's parts are (PART c
% with PART c1: a c11 of each). Error has `name`, to be shown at.
name_clash(Decls, Line, part(Name, _), _{line: Line, name: Name, message: M}) :-
    member(_-part(Other, _), Decls),
    Other \== Name,
    part_name(Other, _, Name),
    format(string(M), "part ~w: the parts of PART ~w are named so (~w1, ~w2, ...); choose another name",
           [Name, Other, Other, Other]).
name_clash(Decls, Line, D, _{line: Line, name: Name, message: M}) :-
    \+ D = part(_, _),
    arg(1, D, Name),
    member(_-feeder(_, Part, _, _, _), Decls),
    part_name(Part, N, Name),
    N >= 1,
    aggregate_all(sum(C), member(_-feeder(_, Part, _, _, C), Decls), Count),
    N =< Count,
    functor(D, Kind, _),
    format(string(M), "~w ~w: a part in the feeders is ~w (PART ~w: ~w1, ~w2, ...); choose another name",
           [Kind, Name, Name, Part, Part, Part]).

% scratch_run(+Kind, -Run): the id of a run of its own for this thread, so
% that calls may run at once.
scratch_run(Kind, Run) :-
    thread_self(Me),
    format(atom(Run), "~w-~w", [Kind, Me]).

% scratch_world(+Kind, +Decls:list(pair), -Run, +Goal): Goal, once, with
% Run a scratch run whose world Decls (Line-Declaration pairs) declare,
% forgotten after.
scratch_world(Kind, Decls0, Run, Goal) :-
    pairs_values(Decls0, Decls),
    scratch_run(Kind, Run),
    setup_call_cleanup(
        declare_world(Run, Decls),
        once(Goal),
        forget_world(Run)).

%!  intended(+Run, -Intended:dict) is det.
%
%   What the program means to leave behind, when every instruction does
%   what it should, followed from InitialModel as ExpectedModel follows a
%   run (each instruction's postconditions anticipated in turn; one made of
%   others by its parts, worked out in the model it starts in): `places`,
%   where it puts parts down (the part_placed facts at the end, each
%   `_{frame: Text, at: [X, Y, Z]}`), and `held`, whether the hand ends
%   holding a part (object_held). Called as a run starts, it is what the
%   simulator's ground truth is held against at its end, whatever the
%   monitor saw on the way.
intended(Run, _{places: Places, held: Held}) :-
    model(Run, initial, M0),
    findall(I, run_instruction(Run, _, I), Is),
    foldl(anticipate_instruction(Run), Is, M0, M),
    findall(At, ( member(part_placed(_, At), M), acyclic_term(At) ), Ats0),
    sort(Ats0, Ats),
    findall(_{frame: Text, at: XYZ},
            ( member(At, Ats),
              place_xyz(Run, M, At, XYZ),
              fact_text(At, Text) ),
            Places),
    (   memberchk(object_held, M) -> Held = @(true) ; Held = @(false) ).

%!  meant(+Run, -Meant:dict) is det.
%
%   What the program of Run means to leave behind, the fixtures it fills
%   and whether the hand ends holding a part (kb_verdict:meant/3): what
%   verdict/3 holds the ground truth against.
meant(Run, Meant) :-
    intended(Run, Intended),
    meant(Run, Intended, Meant).

anticipate_instruction(Run, I, M0, M) :-
    (   primitive_parts(Run, M0, [I], Parts) -> true ; Parts = [] ),
    foldl(anticipate_part(Run), Parts, M0, M).

% (The camera is not read on the way: a part the hand takes is no longer
% seen where it stood.)
anticipate_part(Run, I, M0, M) :-
    (   apply_postcondition(Run, I, M0, anticipate, M1)
    ->  (   memberchk(held_part = P, M1), \+ memberchk(held_part = P, M0)
        ->  exclude(seen_part(P), M1, M)
        ;   M = M1
        )
    ;   M = M0
    ).

seen_part(P, part_seen(P, _)).

%!  walk(+Decls, +Instrs, +Readings:dict, -Steps:list(dict)) is det.
%
%   What the program does to the parts when every instruction does what it
%   should, followed as intended/2 follows it, from the InitialModel that
%   Readings give (the cell at rest as the program declares it): one dict
%   for each step it carries out (each part of an instruction made of
%   others), with `index` (of the program instruction), `at` ([X, Y, Z],
%   where the hand is after it) and `does`: `grasps` (the hand comes to hold
%   a part), `lets_go` (the part it held is put down where the hand is, and
%   stays there to the end: `stays` true, or is taken again later: false),
%   `closes_on_nothing` or `none`; with `part` and `size` (declared) where a
%   part is concerned. What a cell check (sim/cell.py) holds against the
%   cell, before any run.
walk(DeclDicts, InstrDicts, Readings, Steps) :-
    scratch_run(walk, Run),                   % a whole run, of its own
    setup_call_cleanup(
        start_run(Run, DeclDicts, InstrDicts, Readings, _),
        walk_run(Run, Steps),
        end_run(Run)).

walk_run(Run, Steps) :-
    model(Run, initial, M0),
    findall(K-I, run_instruction(Run, K, I), Is),
    foldl(walk_instruction(Run), Is, M0-[], M-Steps0),
    reverse(Steps0, Steps1),
    maplist(stays(M), Steps1, Steps).

walk_instruction(Run, K-I, M0-S0, M-S) :-
    (   primitive_parts(Run, M0, [I], Parts) -> true ; Parts = [] ),
    foldl(walk_part(Run, K), Parts, M0-S0, M-S).

walk_part(Run, K, I, M0-S0, M-[Step-Put|S0]) :-
    anticipate_part(Run, I, M0, M),
    (   memberchk(arm = A, M), place_xyz(Run, M, A, XYZ) -> At = XYZ ; At = [] ),
    step_does(M0, M, Does, Part0, Put),
    Step0 = _{index: K, at: At, does: Does},
    (   Part0 == none
    ->  Step = Step0
    ;   fact_text(Part0, Part),               % a part's name, as a rule may have made it
        (   with_model(Run, M, kb_world:part_size(Part0, Size)), finite(Size)
        ->  true
        ;   Size = 0
        ),
        Step = Step0.put(_{part: Part, size: Size})
    ).

% Where place At is, when it is somewhere: three finite numbers (what rules
% make of places may be any term; what goes to Python is never one).
place_xyz(Run, M, At, [X, Y, Z]) :-
    acyclic_term(At),
    catch(with_model(Run, M, position(At, xyz(X, Y, Z))), error(_, _), fail),
    maplist(finite, [X, Y, Z]).

% What a step did to the parts, by what the model anticipates after it (and
% the part_placed fact it added, for a part let go).
step_does(M0, M, grasps, Part, none) :-
    \+ memberchk(object_held, M0), memberchk(object_held, M), !,
    (   memberchk(held_part = Part, M) -> true ; Part = a_part ).
step_does(M0, M, lets_go, Part, part_placed(Part, At)) :-
    member(part_placed(Part, At), M), \+ memberchk(part_placed(Part, At), M0), !.
step_does(M0, M, closes_on_nothing, none, none) :-
    memberchk(grasp_missed_at = X, M), \+ memberchk(grasp_missed_at = X, M0), !.
step_does(_, _, none, none, none).

% A part let go stays where it was put when the model at the end has it there.
stays(M, Step0-Put, Step) :-
    (   Step0.does == lets_go
    ->  (   memberchk(Put, M) -> S = @(true) ; S = @(false) ),
        Step = Step0.put(stays, S)
    ;   Step = Step0
    ).

%!  coverage(+Decls, +Instrs, +Strikes, -Report:list(dict)) is det.
%
%   The knowledge gaps of a program, read from the knowledge alone. Strikes
%   has, for each instruction in order, the faults that can strike during
%   it: `_{fault: Type, threatens: [_{goal: G, when: W}, ...]}`, G a fact a
%   fault of Type can take from the world (text), W the fact that must be
%   expected then for it to (`true`: always). For each instruction:
%   `index`, `line`, `instruction`, `establishes` and `needs` (facts,
%   `_{fact, rules}`: the recovery rules whose goals could obtain it
%   again), `faults` (`_{fault, threatens: [_{fact, rules}]}`, the goals at
%   risk at that point of the program), `gaps` (the facts of those with no
%   rule) and `unrecoverable` (the facts established or needed that no rule
%   could obtain).
%
%   What is expected along the program is followed symbolically, from an
%   empty hand: each instruction's postconditions applied, a condition the
%   sensors settle taken as the expected model anticipates it (it holds).
coverage(DeclDicts, InstrDicts, Strikes, Report) :-
    program_terms(DeclDicts, InstrDicts, Decls0, Instrs),
    length(Instrs, N),
    length(Strikes, NS),
    must_be(oneof([N]), NS),
    scratch_world(coverage, Decls0, Run,
                  coverage_rows(Run, 1, Instrs, Strikes,
                                [clear_hand, arm = _, hand_opening = _], Report)).

coverage_rows(_, _, [], [], _, []).
coverage_rows(Run, K, [Line-I|Is], [S|Ss], Held0, [R|Rs]) :-
    instruction_coverage(Run, K, Line, I, S, Held0, Held, R),
    K1 is K + 1,
    coverage_rows(Run, K1, Is, Ss, Held, Rs).

instruction_coverage(Run, K, Line, I, Strikes, Held0, Held,
                     _{index: K, line: Line, instruction: Text, establishes: ET, needs: NT,
                       faults: FT, gaps: Gaps, unrecoverable: UT}) :-
    instruction_text(I, Text),
    (   clause(kb_rules:post(I, Effects), _) -> true ; Effects = [] ),
    findall(F, ( clause(kb_rules:post(I, Any), _), established(Any, F) ), Es0),
    sort(Es0, Es),
    with_model(Run, [], ( kb_rules:prec(I, Ps) -> true ; Ps = [] )),
    expected_after(Effects, Held0, Held),
    maplist(fact_rules, Es, ET),
    maplist(fact_rules, Ps, NT),
    append(Held0, Held, During),
    maplist(fault_coverage(During), Strikes, FT),
    findall(G, ( member(F, FT), member(T, F.threatens), T.rules == [], G = T.fact ), Gaps0),
    sort(Gaps0, Gaps),
    append(Es, Ps, All),
    include(unrecoverable, All, Us),
    maplist(fact_text, Us, UT).

fault_coverage(During, Strike, _{fault: Type, threatens: Ts}) :-
    atom_string(Type, Strike.fault),
    findall(T, ( member(Threat, Strike.threatens),
                 threat_at_risk(Threat, During, Goal),
                 fact_rules(Goal, T) ), Ts).

threat_at_risk(Threat, During, Goal) :-
    term_string(Goal, Threat.goal, [module(kb_ops)]),
    term_string(When, Threat.when, [module(kb_ops)]),
    (   When == true -> true ; expected_holds(When, During) ).

% The recovery rules (in the order they are tried) with a goal like F, found
% through the index of what their goals are about.
fact_rules(F, _{fact: Text, rules: Names}) :-
    fact_text(F, Text),
    findall(Name, ( recovery_rule_for([F], Name, to_obtain Gs when _ do _, _, _),
                    member(G, Gs), \+ G \= F ), Names0),
    list_to_set(Names0, Names).

% What an instruction's postcondition establishes: the facts it adds or updates.
established(Effects, F) :-
    member(Op, [add, upd]),
    effect_fact(Effects, Op, F).

unrecoverable(F) :-
    fact_rules(F, R),
    R.rules == [].

%   expected_after(+Effects, +Held0, -Held): the facts expected after the
%   effects, followed symbolically (facts with unbound parts stand for any).
expected_after([], H, H).
expected_after([E|Es], H0, H) :-
    expected_effect(E, H0, H1),
    expected_after(Es, H1, H).

expected_effect(if C then T else Else, H0, H) :- !,
    (   expected_holds(C, H0) -> expected_after(T, H0, H) ; expected_after(Else, H0, H) ).
expected_effect(if C then T, H0, H) :- !,
    (   expected_holds(C, H0) -> expected_after(T, H0, H) ; H = H0 ).
expected_effect(add(F), H0, [G|H0]) :- !, copy_term(F, G).
expected_effect(upd(A = V), H0, [G|H]) :- !,
    exclude(may_be(A = _), H0, H),
    copy_term(A = V, G).
expected_effect(upd(F), H0, [G|H0]) :- !, copy_term(F, G).
expected_effect(del(F), H0, H) :- !,
    exclude(may_be(F), H0, H).
expected_effect(_, H, H).

may_be(F, X) :- \+ X \= F.

expected_holds(sensed(_), _) :- !.         % the expected model anticipates what sensors settle
expected_holds(knowing_that(_), _) :- !.
expected_holds(not C, H) :- !, \+ expected_holds(C, H).
expected_holds(C, H) :- member(X, H), may_be(C, X), !.

%!  part_kinds(+Decls, +Instrs, -Kinds:list(list)) is det.
%
%   For each instruction defined by others, what each of its parts does
%   (`move`, `hand`), as far as they can be worked out before a run (in an
%   empty model: a definition that reads the model, grab_object/2 say, is
%   known only as it runs); `[]` for the others.
part_kinds(DeclDicts, InstrDicts, Kinds) :-
    program_terms(DeclDicts, InstrDicts, Decls0, Instrs),
    scratch_world(parts, Decls0, Run,
                  findall(K, ( member(_-I, Instrs), static_part_kinds(Run, I, K) ), Kinds)).

static_part_kinds(Run, I, Kinds) :-
    (   instruction_kind(I, compound),
        catch(primitive_parts(Run, [], [I], Parts), error(_, _), fail),
        Parts \== []
    ->  maplist(instruction_kind, Parts, Kinds)
    ;   Kinds = []
    ).

%!  places(+Decls:list(dict), -Places:list(dict)) is det.
%
%   Every place the declarations name, where it is: each FRAME (`kind`
%   frame), each slot of each FEEDER (feeder_slot, with `slot` from 1 and
%   the `size` of its part and the `part` there, named by part_name/3) and
%   each FIXTURE's top (fixture), with `name`, `line` and `at` ([X, Y, Z]).
places(DeclDicts, Places) :-
    program_terms(DeclDicts, [], Decls0, _),
    scratch_world(places, Decls0, Run,
                  findall(P, ( member(Line-D, Decls0), place(Run, Decls0, Line, D, P) ), Places)).

place(Run, _, Line, frame(Name, _), _{kind: frame, name: Name, line: Line, at: [X, Y, Z]}) :-
    with_model(Run, [], position(Name, xyz(X, Y, Z))).
place(_, Decls, Line, Feeder,
      _{kind: feeder_slot, name: Name, slot: K, size: Size, part: PartName, line: Line,
        at: [X, Y, Z]}) :-
    Feeder = feeder(Name, Part, _, _, _),
    (   memberchk(_-part(Part, Size), Decls) -> true ; Size = 0 ),
    % the parts of Part in the feeders declared before this one come first
    aggregate_all(sum(C), ( member(L-feeder(_, Part, _, _, C), Decls), L < Line ), Before),
    slot_position(Feeder, K, xyz(X, Y, Z)),
    N is Before + K,
    part_name(Part, N, PartName).
place(_, _, Line, fixture(Name, xyz(X, Y, Z)), _{kind: fixture, name: Name, line: Line, at: [X, Y, Z]}).
