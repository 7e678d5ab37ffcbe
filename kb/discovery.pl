:- module(kb_discovery,
          [ candidates/5            % +Decls, +Instrs, +Goals:list(string), +Facts:list(string), -Candidates:list(dict)
          ]).
:- use_module(ops, [op(_, _, _)]).
:- use_module(library(lists), [member/2, append/3, nth1/3, nth1/4]).
:- use_module(library(apply), [maplist/3, include/3, exclude/3]).
:- use_module(library(solution_sequences), [limit/2, distinct/2]).
:- use_module(library(yall), [(>>)/2, (>>)/3]).
:- use_module(world, [with_model/3]).
:- use_module(models, [condition/1, effect_fact/3, fact_words/2]).
:- use_module(rulebase, [recovery_rule_for/5]).
:- use_module(language, [program_terms/4]).
:- use_module(analysis, [scratch_world/4]).
:- use_module(settings, [kb_setting/2]).
:- use_module(rules, []).

/** <module> Recovery rules a search may try: found from the knowledge

Where a run halted, the monitor knew the goals it could not obtain (facts
ExpectedModel has and CurrentModel lacks) and CurrentModel. candidates/5
proposes recovery rules for those goals, shortest first, from what the
knowledge base already says, never from constants:

  - regression through the postconditions: an instruction whose
    postcondition makes the goal (an ADD or UPD of it, a DEL of a fact the
    goal says is not there) is an action that obtains it (`OPEN HAND TO W`
    for `hand_opening = W`); one whose argument the goal does not give is
    given the setting its kind of value is bounded by (an opening:
    max_hand_opening);
  - a rule that is about the goal but did not apply, with the condition
    that did not hold in CurrentModel replaced by what did hold there
    instead (its opposite), its actions kept: `hand_too_closed` needs an
    empty hand; where the hand still holds the part, opening it is the
    same action under another condition;
  - a stop, saying in words what held (a rule that ends such a run at the
    first sign, when nothing obtains the goal).

Every candidate's conditions include the facts of CurrentModel that tell
the failing state apart (the hand's flags: `object_held`,
`fingers_stalled`, `touch_sensor_suspect`, ...), so that a rule the search
proposes applies where it was found and leaves other states alone. Each is
a rule text, checked as any rule text is when it is added (kb_rule_texts),
and proven or refused in physics by the caller
(bridge/campaigns/discover.py), never here.
*/

%!  candidates(+Decls, +Instrs, +Goals:list(string), +Facts:list(string), -Candidates) is det.
%
%   Candidates, each `_{text, goal, kind}` (the rule text, named
%   `discovered`; the goal in words, as it was where the run halted; kind
%   `regression`, `relaxed` or `stop`), for each of Goals (texts of facts)
%   that does not hold in Facts (CurrentModel, texts), in the world of the
%   program (Decls, Instrs as for check/3): shortest first, at most
%   max_discovery_candidates.
candidates(DeclDicts, InstrDicts, GoalTexts, FactTexts, Candidates) :-
    program_terms(DeclDicts, InstrDicts, Decls, _),
    maplist(text_term, GoalTexts, Goals),
    maplist(text_term, FactTexts, Facts),
    kb_setting(max_discovery_candidates, Max),
    scratch_world(discovery, Decls, Run,
                  findall(C, limit(Max, distinct(T, ( candidate(Run, Goals, Facts, C),
                                                           get_dict(text, C, T) ))),
                          Candidates0)),
    sort(length, @=<, Candidates0, Candidates1),   % stable: shortest first
    maplist([C0, C]>>del_dict(length, C0, _, C), Candidates1, Candidates).

text_term(Text, Term) :-
    term_string(Term, Text, [module(kb_ops)]).

candidate(Run, Goals, Facts, C) :-
    member(Goal0, Goals),
    \+ with_model(Run, Facts, once(condition(Goal0))),  % what holds needs no rule
    general(Goal0, Goal),
    flags(Facts, Flags),
    (   regression(Goal, Flags, Conditions, Actions), Kind = regression
    ;   relaxed(Run, Goal0, Goal, Facts, Flags, Conditions, Actions), Kind = relaxed
    ;   stop(Flags, Conditions, Actions), Kind = stop
    ),
    \+ ( member(X, Conditions), X == Goal ),      % a rule for what its conditions say holds
    rule_text(Goal, Conditions, Actions, Text),
    length(Actions, N),
    fact_words(Goal0, Words),                  % as it was where the run halted
    C = _{text: Text, goal: Words, kind: Kind, length: N}.

% The goal with its constants (a frame, a part, a number) as variables: a
% rule about every part, frame or width, bound by its conditions.
general(not F0, not F) :- !, general(F0, F).
general(F0, F) :-
    F0 =.. [Name|Args0],
    maplist([A, _]>>atomic(A), Args0, _),
    !,
    length(Args0, N), length(Args, N),
    (   Name == (=) -> Args0 = [Attribute, _], Args = [Attribute, _] ; true ),
    F =.. [Name|Args].
general(F, F).

% The facts without arguments CurrentModel holds (the hand's and the
% sensors' flags): what tells the failing state apart.
flags(Facts, Flags) :-
    include(atom, Facts, Flags0),
    sort(Flags0, Flags).

% An instruction whose postcondition makes the goal.
regression(Goal, Flags, Conditions, [I]) :-
    kb_rules:instruction(I, _),
    clause(kb_rules:post(I, Effects), _),
    makes(Effects, Goal),
    term_variables(I, Vs),
    term_variables(Goal, Bound),
    exclude(in_eq(Bound), Vs, Free),
    bounded_by(I, Free, Settings),
    append(Flags, Settings, Conditions).

makes(Effects, not F) :- !,
    effect_fact(Effects, del, F).
makes(Effects, F) :-
    (   effect_fact(Effects, add, F) ; effect_fact(Effects, upd, F) ), !.

in_eq(Xs, X) :- member(Y, Xs), Y == X, !.

% An instruction argument the goal leaves free: the setting that bounds its
% kind of value. Only an opening is so given: opening wide empties the hand
% whatever the part; closing to the largest opening would hold nothing, so a
% close_hand the goal does not size is no candidate.
bounded_by(_, [], []) :- !.
bounded_by(I, [V], [V is max_hand_opening]) :-
    I =.. [Name, Arg], Arg == V, memberchk(Name, [open_hand]), !.

% A rule about the goal whose condition did not hold, that condition
% replaced by the flags that held instead. Its conditions are tried on a
% copy, the goal as it was (Goal0): the rule keeps its variables.
relaxed(Run, Goal0, Goal, Facts, Flags, Conditions, Actions) :-
    recovery_rule_for([Goal], _Name, to_obtain Gs when Ss do Actions, _, _),
    nth1(K, Gs, Goal),
    copy_term(Gs-Ss, GsC-SsC),
    nth1(K, GsC, Goal0),
    unmet(Run, Facts, SsC, 1, Unmet, At),
    Unmet \= (_ = _),                          % a value, not a flag: nothing to replace it with
    opposite(Unmet, Flags, Instead),
    nth1(At, Ss, _, Kept),
    Conditions = [Instead|Kept],
    copy_term(Gs-Conditions, GsC1-Check),
    nth1(K, GsC1, Goal0),
    with_model(Run, Facts, conditions_hold(Check)).

unmet(Run, M, [C|Cs], K, Unmet, At) :-
    (   with_model(Run, M, once(condition(C)))
    ->  K1 is K + 1,
        unmet(Run, M, Cs, K1, Unmet, At)
    ;   Unmet = C, At = K
    ).

conditions_hold([]).
conditions_hold([C|Cs]) :- once(condition(C)), conditions_hold(Cs).

% What holds in place of a flag that did not: the hand holds a part where
% it was to be empty, and so on (kb_rules' flags that exclude each other).
opposite(clear_hand, Flags, object_held) :- memberchk(object_held, Flags), !.
opposite(object_held, Flags, clear_hand) :- memberchk(clear_hand, Flags), !.
opposite(not F, Flags, F) :- memberchk(F, Flags), !.
opposite(F, Flags, not F) :- atom(F), \+ memberchk(F, Flags).

% Stop at once, saying what held: for a state nothing obtains the goal from.
stop(Flags, Flags, [stop(Reason)]) :-
    Flags \== [],
    maplist(fact_words, Flags, Words),
    atomic_list_concat(Words, ', ', Held),
    format(string(Reason), "~w: no recovery obtains what the program expects from here", [Held]).

% The rule as a text in the paper's notation, its variables named.
rule_text(Goal, Conditions, Actions, Text) :-
    copy_term(t(Goal, Conditions, Actions), t(G, Cs, As)),
    numbervars(t(G, Cs, As), 0, _),
    format(string(Text), "recovery_rule(discovered, to_obtain ~W when ~W do ~W).",
           [ [G], [quoted(true), numbervars(true), module(kb_ops), spacing(next_argument)],
             Cs, [quoted(true), numbervars(true), module(kb_ops), spacing(next_argument)],
             As, [quoted(true), numbervars(true), module(kb_ops), spacing(next_argument)] ]).
